"""PromptConfig validation, Trajectory/Route contracts, EpisodeStorage and the buffer-to-tree bridge."""

import numpy as np
import pytest

from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.prompting.bridge import discounted_returns, random_trajectories, top_trajectories, trajectories_at
from sb3_ctx.prompting.config import PromptConfig
from sb3_ctx.prompting.trajectory import Route, Trajectory


def make_trajectory(length: int, n_agents: int = 2, obs_dim: int = 3, reward: float = 1.0, terminated=False):
    obs = np.arange((length + 1) * n_agents * obs_dim, dtype=np.float32).reshape(length + 1, n_agents, obs_dim)
    return Trajectory(
        obs=obs,
        state=obs.reshape(length + 1, -1),
        actions=np.zeros((length, n_agents), dtype=np.int64),
        rewards=np.full(length, reward, dtype=np.float32),
        terminated=terminated,
    )


def test_config_defaults_follow_table_3():
    config = PromptConfig()
    assert (config.sample_width, config.prune_width, config.max_depth, config.prune_depth) == (15, 7, 25, 13)
    assert config.predictor_train_interval == 400
    assert config.switch_threshold == pytest.approx(0.1)


def test_config_unknown_key_names_it_and_lists_valid_ones():
    with pytest.raises(ValueError, match=r"sample_widht.*valid keys are:.*sample_width"):
        PromptConfig.from_dict({"sample_widht": 3})


@pytest.mark.parametrize(
    ("field", "value"),
    [("sample_width", 0), ("n_clusters", 2.5), ("gamma", 1.5), ("route_noise", "perlin"), ("predictor_lr", 0.0)],
)
def test_config_out_of_range_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"PromptConfig.{field}"):
        PromptConfig.from_dict({field: value})


def test_config_prune_width_cannot_exceed_sample_width():
    with pytest.raises(ValueError, match="prune_width"):
        PromptConfig(sample_width=5, prune_width=6)


def test_config_round_trips_through_dict():
    config = PromptConfig(sample_width=20, switch_threshold=None)
    assert PromptConfig.from_dict(config.to_dict()) == config
    assert config.replace(n_routes=4).n_routes == 4


def test_trajectory_returns_by_hand():
    trajectory = Trajectory(
        obs=np.zeros((4, 1, 2)),
        state=np.zeros((4, 2)),
        actions=np.zeros((3, 1)),
        rewards=np.array([1.0, 0.0, 2.0]),
        terminated=True,
    )
    # G_2 = 2; G_1 = 0 + 0.5 * 2 = 1; G_0 = 1 + 0.5 * 1 = 1.5
    np.testing.assert_allclose(trajectory.returns(0.5), [1.5, 1.0, 2.0])
    assert trajectory.episode_return() == pytest.approx(3.0)
    assert trajectory.actions.dtype == np.int64


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"obs": np.zeros((3, 1, 2))}, "Trajectory.obs"),
        ({"state": np.zeros((4,))}, "Trajectory.state"),
        ({"actions": np.zeros((3, 2))}, "Trajectory.actions"),
        ({"actions": np.full((3, 1), 0.5)}, "integer"),
        ({"rewards": np.zeros(0)}, "Trajectory.rewards"),
    ],
)
def test_trajectory_rejects_bad_shapes(kwargs, message):
    fields = {
        "obs": np.zeros((4, 1, 2)),
        "state": np.zeros((4, 2)),
        "actions": np.zeros((3, 1)),
        "rewards": np.zeros(3),
        "terminated": False,
        **kwargs,
    }
    with pytest.raises(ValueError, match=message):
        Trajectory(**fields)


def test_route_from_trajectory_pairs_each_obs_with_the_next():
    trajectory = make_trajectory(3)
    route = Route.from_trajectory(trajectory)
    assert route.length == 3
    np.testing.assert_array_equal(route.next_obs[0], trajectory.obs[1])
    with pytest.raises(ValueError, match="Route.actions"):
        Route(obs=route.obs, actions=route.actions[:2], next_obs=route.next_obs, rewards=route.rewards)


def test_storage_batch_masks_padding_and_marks_only_real_terminations():
    storage = EpisodeStorage(capacity=4, max_length=5, n_agents=2, obs_dim=3, state_dim=6)
    storage.add(make_trajectory(2, terminated=True))
    storage.add(make_trajectory(5, terminated=False))
    batch = storage.batch(np.array([0, 1]))
    assert batch.obs.shape == (2, 6, 2, 3) and batch.actions.shape == (2, 5, 2)
    np.testing.assert_array_equal(batch.filled[0], [True, True, False, False, False])
    assert batch.filled[1].all()
    # Episode 0 terminated at its last step; episode 1 was truncated, so nothing is terminal.
    np.testing.assert_array_equal(batch.terminated[0], [False, True, False, False, False])
    assert not batch.terminated[1].any()
    assert (batch.rewards[0, 2:] == 0).all()


def test_storage_ring_overwrites_oldest_and_reports_newest_rows():
    storage = EpisodeStorage(capacity=3, max_length=4, n_agents=2, obs_dim=3, state_dim=6)
    for i in range(5):
        storage.add(make_trajectory(1 + i % 4, reward=float(i)))
    assert len(storage) == 3 and storage.n_added == 5
    np.testing.assert_array_equal(storage.newest_indices(3), [0, 1])
    # Row 0 now holds episode 3 (reward 3.0 over 4 steps).
    assert trajectories_at(storage, [0])[0].episode_return() == pytest.approx(12.0)


def test_storage_rejects_mismatched_episodes():
    storage = EpisodeStorage(capacity=2, max_length=3, n_agents=2, obs_dim=3, state_dim=6)
    with pytest.raises(ValueError, match="max_length"):
        storage.add(make_trajectory(4))
    with pytest.raises(ValueError, match="does not fit"):
        storage.add(make_trajectory(2, n_agents=1))


def test_storage_state_dict_round_trip():
    storage = EpisodeStorage(capacity=3, max_length=4, n_agents=2, obs_dim=3, state_dim=6)
    for i in range(4):
        storage.add(make_trajectory(2 + i % 2, reward=float(i)))
    data = storage.state_dict()
    # Views of the stored rows: saving a full replay does not hold it twice in memory.
    assert all(np.shares_memory(data[name], getattr(storage, name)) for name in ("obs", "state", "actions"))
    restored = EpisodeStorage.from_state_dict(data)
    assert restored.n_added == 4 and len(restored) == 3
    np.testing.assert_array_equal(restored.obs, storage.obs)
    np.testing.assert_array_equal(restored.lengths, storage.lengths)
    assert not np.shares_memory(restored.obs, storage.obs)
    # Without copying, the arrays of a full buffer are taken over (as loading a replay file does).
    owned = {name: value.copy() if isinstance(value, np.ndarray) else value for name, value in data.items()}
    assert not np.shares_memory(EpisodeStorage.from_state_dict(owned).obs, owned["obs"])
    adopted = EpisodeStorage.from_state_dict(owned, copy=False)
    assert all(getattr(adopted, name) is owned[name] for name in ("obs", "actions", "rewards", "lengths"))
    assert adopted.state is owned["state"] and adopted.n_added == 4
    np.testing.assert_array_equal(adopted.batch(np.array([0, 2])).obs, storage.batch(np.array([0, 2])).obs)


def test_storage_with_the_state_from_the_observations_stores_them_once():
    stored = EpisodeStorage(capacity=3, max_length=4, n_agents=2, obs_dim=3, state_dim=6)
    joined = EpisodeStorage(capacity=3, max_length=4, n_agents=2, obs_dim=3, state_dim=6, state_from_obs=True)
    for i in range(4):
        for storage in (stored, joined):
            storage.add(make_trajectory(2 + i % 2, reward=float(i)))
    batch, expected = joined.batch(np.array([0, 2])), stored.batch(np.array([0, 2]))
    np.testing.assert_array_equal(batch.state, expected.state)
    assert batch.state_from_obs and np.shares_memory(batch.state, batch.obs) and not expected.state_from_obs
    np.testing.assert_array_equal(trajectories_at(joined, [1])[0].state, trajectories_at(stored, [1])[0].state)
    assert joined.state.base is not None and "state" not in joined.state_dict()  # a view: no second copy
    restored = EpisodeStorage.from_state_dict(joined.state_dict())
    assert restored.state_from_obs and restored.n_added == 4
    np.testing.assert_array_equal(restored.state, stored.state)
    other = make_trajectory(2)
    with pytest.raises(ValueError, match="not its agents' observations joined"):
        joined.add(Trajectory(other.obs, other.state + 1.0, other.actions, other.rewards, other.terminated))
    with pytest.raises(ValueError, match="state_dim = n_agents \\* obs_dim = 6, got 5"):
        EpisodeStorage(capacity=3, max_length=4, n_agents=2, obs_dim=3, state_dim=5, state_from_obs=True)


def test_storage_saved_before_state_from_obs_loads_with_its_states():
    storage = EpisodeStorage(capacity=3, max_length=4, n_agents=2, obs_dim=3, state_dim=6)
    storage.add(make_trajectory(3))
    old_dict = {key: value for key, value in storage.state_dict().items() if key != "state_from_obs"}
    restored = EpisodeStorage.from_state_dict(old_dict)
    assert not restored.state_from_obs
    np.testing.assert_array_equal(restored.state, storage.state)
    # An old pickle (DRQN's replay buffer pickles its storage) had the states as the attribute ``state``.
    old_pickle = {**vars(storage), "state": storage.state.copy()}
    del old_pickle["_state"]
    unpickled = EpisodeStorage.__new__(EpisodeStorage)
    unpickled.__setstate__(old_pickle)
    assert not unpickled.state_from_obs
    np.testing.assert_array_equal(unpickled.state, storage.state)


def test_bridge_selects_top_returns_best_first():
    storage = EpisodeStorage(capacity=10, max_length=4, n_agents=2, obs_dim=3, state_dim=6)
    for reward in [0.5, 3.0, -1.0, 2.0, 1.0]:
        storage.add(make_trajectory(2, reward=reward))
    # Discounted return of two equal rewards r with gamma 0.5: r + 0.5 r = 1.5 r.
    np.testing.assert_allclose(discounted_returns(storage, 0.5), [0.75, 4.5, -1.5, 3.0, 1.5])
    best = top_trajectories(storage, 2, gamma=0.5)
    assert [t.rewards[0] for t in best] == [3.0, 2.0]
    assert len(top_trajectories(storage, 50, gamma=0.5)) == 5
    sample = random_trajectories(storage, 3, np.random.default_rng(0))
    assert len(sample) == 3 and len({t.rewards[0] for t in sample}) == 3
    with pytest.raises(IndexError, match="holds no episode"):
        trajectories_at(storage, [7])
