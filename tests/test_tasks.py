"""The task families beyond plain MPE: lbf-*, rware-* and spread's -fixed / -sparse variants, against upstream."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from test_vector_env import play_against_tasks

from sb3_ctx.envs import FAMILIES, TaskFamily, make_task, make_vec_task, parse_task_id, pattern_parser
from sb3_ctx.envs.gymnasium_task import GymnasiumTask
from sb3_ctx.envs.heuristics import random_task_returns
from sb3_ctx.envs.spread_variants import DEFAULT_FIXED_STARTS, SPARSE_RADIUS, fixed_starts
from sb3_ctx.envs.suite import register_family
from sb3_ctx.envs.vector import Mpe2VecTask

LBF_IDS = {
    "lbf-8x8-2p-2f-coop": "Foraging-8x8-2p-2f-coop-v3",
    "lbf-2s-10x10-3p-3f": "Foraging-2s-10x10-3p-3f-v3",
    "lbf-5x5-2p-1f": "Foraging-5x5-2p-1f-v3",
    "lbf-6x6-4p-2f": "Foraging-6x6-4p-2f-v3",
}
RWARE_IDS = {"rware-tiny-2ag": "rware-tiny-2ag-v2", "rware-small-4ag-hard": "rware-small-4ag-hard-v2"}


def _upstream_episodes(task_id: str, upstream: str, seed: int, n_episodes: int, masked_policy: bool) -> tuple[int, int]:
    """
    Play ``n_episodes`` of our task and of ``gym.make(upstream)`` side by side (same seed, same actions), comparing
    observations, per-agent rewards, episode ends and (lbf) the masks with upstream's valid actions.

    :return: The steps compared, and how many agent actions taken were unavailable.
    """
    ours, theirs = make_task(task_id), gym.make(upstream).unwrapped
    rng = np.random.default_rng(seed)
    steps = unavailable = 0
    for episode in range(n_episodes):
        obs, state, _ = ours.reset(seed=seed + episode)
        up_obs, _ = theirs.reset(seed=seed + episode)
        while True:
            np.testing.assert_array_equal(obs, np.stack(up_obs))
            np.testing.assert_array_equal(state, np.concatenate(up_obs))
            avail = ours.avail_actions()
            if ours.has_action_masks:
                valid = [[a.value for a in theirs._valid_actions[p]] for p in theirs.players]
                assert [np.flatnonzero(row).tolist() for row in avail] == valid
            weights = avail if masked_policy else np.ones_like(avail)
            actions = np.array([rng.choice(np.flatnonzero(row)) for row in weights])
            unavailable += int((np.take_along_axis(avail, actions[:, None], axis=1) == 0).sum())
            obs, state, reward, terminated, truncated, info = ours.step(actions)
            up_obs, up_rewards, up_done, _, _ = theirs.step(actions.tolist())
            steps += 1
            np.testing.assert_array_equal(info["agent_rewards"], np.array(up_rewards, dtype=np.float64))
            assert reward == pytest.approx(float(np.sum(up_rewards)))
            assert (terminated or truncated) == up_done
            if up_done:
                np.testing.assert_array_equal(obs, np.stack(up_obs))
                break
    return steps, unavailable


@pytest.mark.parametrize("task_id", sorted(LBF_IDS))
def test_lbf_plays_lbforaging_step_for_step(task_id: str) -> None:
    steps, unavailable = _upstream_episodes(task_id, LBF_IDS[task_id], seed=3, n_episodes=3, masked_policy=True)
    assert steps > 3 and unavailable == 0


def test_lbf_random_actions_include_unavailable_ones() -> None:
    # Unmasked random actions: lbforaging makes an unavailable action a no-op, identically on both sides.
    steps, unavailable = _upstream_episodes("lbf-8x8-2p-2f-coop", LBF_IDS["lbf-8x8-2p-2f-coop"], 7, 2, False)
    assert steps > 0 and unavailable > 0


@pytest.mark.parametrize("task_id", sorted(RWARE_IDS))
def test_rware_plays_rware_step_for_step(task_id: str) -> None:
    assert _upstream_episodes(task_id, RWARE_IDS[task_id], seed=1, n_episodes=1, masked_policy=False)[0] == 500


def test_lbf_ends_are_terminated_when_all_food_is_loaded_else_truncated() -> None:
    task = make_task("lbf-5x5-2p-1f", episode_limit=200)
    rng = np.random.default_rng(0)
    ends = set()
    for seed in range(30):
        task.reset(seed=seed)
        terminated = truncated = False
        steps = 0
        while not (terminated or truncated):
            actions = [rng.choice(np.flatnonzero(row)) for row in task.avail_actions()]
            _, _, reward, terminated, truncated, _ = task.step(np.array(actions))
            steps += 1
        loaded = int(task.env.field.sum()) == 0
        assert terminated == loaded and truncated == (not loaded) and (truncated == (steps == 200))
        assert not terminated or reward > 0
        ends.add(terminated)
    assert ends == {True, False}


def test_lbf_masks_and_sizes() -> None:
    task = make_task("lbf-3s-8x8-3p-2f")
    assert task.env.sight == 3 and (task.n_agents, task.obs_dim, task.n_actions, task.episode_limit) == (3, 15, 6, 50)
    task.reset(seed=0)
    avail = task.avail_actions()
    assert task.has_action_masks and avail.dtype == np.int8 and avail.shape == (3, 6) and avail[:, 0].all()
    rware = make_task("rware-medium-3ag-easy")
    assert not rware.has_action_masks and rware.episode_limit == 500 and rware.env.request_queue_size == 6
    assert make_task("lbf-5x5-2p-1f", episode_limit=7).env._max_episode_steps == 7


@pytest.mark.parametrize("task_id", ["lbf-8x8-2p-2f-coop", "rware-tiny-2ag"])
def test_make_vec_task_loops_over_make_task(task_id: str) -> None:
    n_envs, limit = 3, 12
    vec = make_vec_task(task_id, n_envs, episode_limit=limit)
    assert isinstance(vec, Mpe2VecTask) and vec.has_action_masks == task_id.startswith("lbf")
    tasks = [make_task(task_id, episode_limit=limit) for _ in range(n_envs)]
    obs, _, _ = vec.reset(seed=10)
    want = [task.reset(seed=10 + b)[0] for b, task in enumerate(tasks)]
    np.testing.assert_array_equal(obs, np.stack(want))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(2 * limit + 3):
        avail = vec.avail_actions()
        np.testing.assert_array_equal(avail, np.stack([task.avail_actions() for task in tasks]))
        actions = np.array([[rng.choice(np.flatnonzero(row)) for row in env] for env in avail])
        obs, state, rewards, terminated, truncated, infos = vec.step(actions)
        for b, task in enumerate(tasks):
            t_obs, t_state, t_reward, t_term, t_trunc, _ = task.step(actions[b])
            assert (rewards[b], terminated[b], truncated[b]) == (t_reward, t_term, t_trunc)
            if t_term or t_trunc:
                ends += 1
                np.testing.assert_array_equal(infos[b]["terminal_observation"], t_obs)
                if vec.has_action_masks:
                    np.testing.assert_array_equal(infos[b]["terminal_avail_actions"], task.avail_actions())
                t_obs, t_state, _ = task.reset()
            np.testing.assert_array_equal(obs[b], t_obs)
            np.testing.assert_array_equal(state[b], t_state)
    assert ends >= n_envs


# --- spread-N-fixed[-K] and spread-N-sparse ------------------------------------------------------------


@pytest.mark.parametrize(
    "task_id", ["spread-3-fixed", "spread-4-fixed-2", "spread-3-sparse", "spread-2-fixed-3-sparse"]
)
def test_spread_variants_vector_backend_plays_mpe2(task_id: str) -> None:
    ends, _, _ = play_against_tasks(task_id, 3, seed=4, steps=55, policy="random")
    assert ends == 6


def test_sparse_rewards_match_where_they_are_won() -> None:
    # One agent chasing its landmark covers it: rewarded steps, the same on both backends.
    ends, _, positive = play_against_tasks("spread-1-sparse", 3, seed=4, steps=30)
    assert ends == 3 and positive > 10


def test_fixed_starts_are_k_configurations_per_task_id() -> None:
    starts = fixed_starts(3, DEFAULT_FIXED_STARTS)
    np.testing.assert_array_equal(starts, fixed_starts(3, 4))
    assert not np.allclose(fixed_starts(3, 5)[:4], starts)
    seen = set()
    for task_id in ("spread-3-fixed", "spread-3-fixed-4"):
        task = make_task(task_id)
        for seed in range(20):
            obs, _, _ = task.reset(seed=seed)
            agents = obs[:, 2:4]  # own positions
            landmarks = agents[0] + obs[0, 4:10].reshape(3, 2)
            config = np.concatenate([agents, landmarks])
            match = [k for k in range(4) if np.allclose(config, starts[k], atol=1e-6)]
            assert len(match) == 1
            seen.add(match[0])
    assert seen == {0, 1, 2, 3}
    vec = make_vec_task("spread-3-fixed-2", 16)
    obs, _, _ = vec.reset(seed=0)
    assert len({tuple(np.round(row[:, 2:4].ravel(), 5)) for row in obs}) == 2


def test_sparse_reward_is_one_exactly_on_covered_steps() -> None:
    task = make_task("spread-3-sparse")
    assert task.reward_mode == "mean"
    task.reset(seed=0)
    world = task.parallel_env.unwrapped.world
    for agent, landmark in zip(world.agents, world.landmarks):
        agent.state.p_pos = landmark.state.p_pos + np.array([SPARSE_RADIUS * 0.5, 0.0])
    _, _, reward, _, _, info = task.step(np.zeros(3, dtype=np.int64))
    assert reward == 1.0 and info["agent_rewards"].tolist() == [1.0, 1.0, 1.0]
    world.agents[0].state.p_pos = world.landmarks[0].state.p_pos + np.array([SPARSE_RADIUS * 1.5, 0.0])
    world.agents[0].state.p_vel[:] = 0.0
    _, _, reward, _, _, _ = task.step(np.zeros(3, dtype=np.int64))
    assert reward == 0.0
    assert make_task("spread-3-sparse", reward="sum").reward_mode == "sum"


def test_plain_spread_is_simple_spread() -> None:
    # The variants build their own env; the plain id keeps mpe2's, hence its golden episodes.
    assert type(make_task("spread-3").parallel_env.unwrapped).__module__.startswith("mpe2.")
    assert type(make_task("spread-3-fixed").parallel_env.unwrapped).__module__ == "sb3_ctx.envs.spread_variants"


# --- the id grammar --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("task_id", "message"),
    [
        ("lbf-8x9-2p-2f", "does not match lbf-"),
        ("lbf-4x4-2p-1f", "S=4, N=2, F=1, K=4 is out of range"),
        ("lbf-9s-8x8-2p-1f", "K=9 is out of range"),
        ("lbf-8x8-2p-2f-ind", "does not match lbf-"),
        ("rware-huge-2ag", "does not match rware-"),
        ("rware-tiny-0ag", "does not match rware-"),
        ("rware-tiny-20ag", "N=20 is out of range"),
        ("spread-3-fixed-0", "K must be an integer"),
        ("spread-3-dense", "unknown variant"),
        ("tag-3-fixed", "unknown variant"),
        ("spread-3-sparse-fixed", "unknown variant"),
    ],
)
def test_bad_ids_name_the_valid_formats(task_id: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as error:
        make_task(task_id)
    assert all(family.id_format in str(error.value) for family in FAMILIES.values())


def test_parsed_ids() -> None:
    assert parse_task_id("lbf-2s-10x10-3p-3f").params == {
        "size": 10,
        "players": 3,
        "food": 3,
        "sight": 2,
        "coop": False,
    }
    assert parse_task_id("rware-large-8ag-hard").params == {"size": "large", "n": 8, "difficulty": "-hard"}
    assert parse_task_id("spread-5-fixed-7-sparse").params == {"n": 5, "fixed": 7, "sparse": True}
    assert parse_task_id("spread-5").params == {"n": 5, "fixed": None, "sparse": False}


def test_a_registered_family_is_known_everywhere(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("sb3_ctx.envs.suite.FAMILIES", dict(FAMILIES))
    family = TaskFamily(
        "lbfx",
        "lbfx-N",
        pattern_parser(r"lbfx-(?P<n>[0-9])", "lbfx-N", lambda groups: {"n": int(groups["n"])}),
        lambda spec, settings: make_task(f"lbf-5x5-{spec.params['n']}p-1f", episode_limit=settings["episode_limit"]),
    )
    register_family(family)
    with pytest.raises(ValueError, match="already registered"):
        register_family(family)
    vec = make_vec_task("lbfx-3", 2)
    assert (vec.n_agents, vec.episode_limit) == (3, 25)
    with pytest.raises(ValueError, match="does not match lbfx-N"):
        make_task("lbfx-x")


def test_random_baseline_takes_only_available_actions(monkeypatch: pytest.MonkeyPatch) -> None:
    original = GymnasiumTask.step

    def checked_step(self: GymnasiumTask, actions: np.ndarray) -> tuple:
        assert self.avail_actions()[np.arange(self.n_agents), actions].all()
        return original(self, actions)

    monkeypatch.setattr(GymnasiumTask, "step", checked_step)
    returns = random_task_returns("lbf-5x5-2p-1f", 10)
    assert returns.shape == (10,) and (returns > 0).any()
