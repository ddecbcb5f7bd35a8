"""The MPE task suite: API conformance, shapes, rewards, the prey heuristic, seeding and bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
from stable_baselines3.common.env_checker import check_env

from sb3_ctx.envs import SINGLE_AGENT_TASKS, MultiAgentTask, make_task
from sb3_ctx.envs.mpe_versions import simple_reference, simple_tag
from sb3_ctx.envs.reference import window_penalty
from sb3_ctx.envs.tag import PreyTagScenario, flee_policy

# (task id, obs_dim, n_actions), obs_dim by hand from each scenario's observation layout.
SHAPES = [
    ("spread-1", 6, 5),  # vel 2 + pos 2 + 1 landmark 2
    ("spread-3", 18, 5),  # 4 + landmarks 6 + others 4 + their comm 4
    ("spread-5", 30, 5),  # 4 + 10 + 8 + 8
    ("tag-1", 12, 5),  # vel 2 + pos 2 + 2 obstacles 4 + prey pos 2 + prey vel 2
    ("tag-3", 16, 5),  # 12 + 2 other predators 4
    ("tag-5", 20, 5),  # 12 + 8
    ("reference-2", 21, 50),  # simple_reference: vel 2 + 3 landmarks 6 + colour 3 + comm 10
    ("reference-3", 41, 50),  # vel 2 + pos 2 + 5 landmarks 10 + others 4 + colour 3 + comm 20
    ("reference-5", 69, 50),  # 4 + 14 + 8 + 3 + 40
]
FAMILY_EXAMPLES = ("spread-3", "tag-3", "reference-2", "reference-5")


def random_episode(task: MultiAgentTask, seed: int) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Play one seeded episode with seeded random actions; return every (obs, state, reward)."""
    rng = np.random.default_rng(seed)
    obs, state, _ = task.reset(seed=seed)
    steps = [(obs, state, 0.0)]
    done = False
    while not done:
        obs, state, reward, terminated, truncated, _ = task.step(rng.integers(task.n_actions, size=task.n_agents))
        steps.append((obs, state, reward))
        done = terminated or truncated
    return steps


# --- API conformance ---------------------------------------------------------------------------


@pytest.mark.parametrize("task_id", ["tag-3", "tag-1", "reference-5", "spread-3"])
def test_parallel_api(task_id: str) -> None:
    parallel_api_test(make_task(task_id).parallel_env, num_cycles=30)


@pytest.mark.parametrize("env_id", SINGLE_AGENT_TASKS)
def test_gym_env_passes_sb3_check_env(env_id: str) -> None:
    env = gym.make(env_id)
    check_env(env.unwrapped)
    assert isinstance(env.observation_space, gym.spaces.Box) and env.observation_space.dtype == np.float32
    assert env.action_space == gym.spaces.Discrete(5)


def test_gym_env_truncates_at_25_and_renders() -> None:
    env = gym.make("spread-1", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6,) and obs.dtype == np.float32
    flags = [env.step(0)[2:4] for _ in range(25)]
    assert flags[:-1] == [(False, False)] * 24 and flags[-1] == (False, True)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


def test_gym_env_takes_overrides() -> None:
    env = gym.make("spread-1", episode_limit=3)
    env.reset(seed=0)
    assert [env.step(1)[3] for _ in range(3)] == [False, False, True]


# --- shapes and dtypes -------------------------------------------------------------------------


@pytest.mark.parametrize(("task_id", "obs_dim", "n_actions"), SHAPES)
def test_shapes_and_dtypes(task_id: str, obs_dim: int, n_actions: int) -> None:
    task = make_task(task_id)
    n = int(task_id.split("-")[1])
    assert (task.n_agents, task.obs_dim, task.state_dim, task.n_actions) == (n, obs_dim, n * obs_dim, n_actions)
    assert task.episode_limit == 25 and task.task_id == task_id
    obs, state, info = task.reset(seed=1)
    assert obs.shape == (n, obs_dim) and obs.dtype == np.float32
    assert state.shape == (n * obs_dim,) and state.dtype == np.float32
    assert isinstance(info, dict)
    np.testing.assert_array_equal(state, task.parallel_env.state())  # mpe2's global state
    obs, state, reward, terminated, truncated, info = task.step(np.zeros(n, dtype=np.int64))
    assert obs.shape == (n, obs_dim) and obs.dtype == np.float32
    assert state.shape == (n * obs_dim,) and state.dtype == np.float32
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    assert info["agent_rewards"].shape == (n,) and info["agent_rewards"].dtype == np.float64
    avail = task.avail_actions()
    assert avail.shape == (n, n_actions) and np.all(avail == 1)
    frame = task.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


def test_state_is_a_copy_of_the_observations() -> None:
    task = make_task("spread-3")
    obs, state, _ = task.reset(seed=0)
    np.testing.assert_array_equal(state, obs.reshape(-1))
    obs[:] = 0.0
    assert np.any(state != 0.0)


@pytest.mark.parametrize("task_id", FAMILY_EXAMPLES)
def test_team_reward_is_sum_or_mean_of_agent_rewards(task_id: str) -> None:
    total, mean = make_task(task_id), make_task(task_id, reward="mean")
    for task in (total, mean):
        task.reset(seed=4)
    for _ in range(5):
        actions = np.arange(total.n_agents) % total.n_actions
        _, _, r_sum, _, _, info = total.step(actions)
        _, _, r_mean, _, _, _ = mean.step(actions)
        assert r_sum == pytest.approx(info["agent_rewards"].sum())
        assert r_mean == pytest.approx(r_sum / total.n_agents)


# --- episode end -------------------------------------------------------------------------------


def test_truncation_at_the_episode_limit_then_error() -> None:
    task = make_task("spread-3")
    task.reset(seed=0)
    flags = [task.step([0, 1, 2])[3:5] for _ in range(25)]
    assert flags[:-1] == [(False, False)] * 24
    assert flags[-1] == (False, True)  # truncated, not terminated
    with pytest.raises(RuntimeError, match="ended"):
        task.step([0, 0, 0])
    task.reset(seed=1)
    task.step([0, 0, 0])  # a reset starts a new episode


def test_episode_limit_override() -> None:
    task = make_task("tag-2", episode_limit=4)
    task.reset(seed=0)
    assert task.episode_limit == 4
    assert [task.step([1, 2])[4] for _ in range(4)] == [False, False, False, True]


def test_step_before_reset_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="reset"):
        make_task("spread-2").step([0, 0])


# --- seeding -----------------------------------------------------------------------------------


@pytest.mark.parametrize("task_id", [*FAMILY_EXAMPLES, "tag-1"])
def test_same_seed_same_episode_bit_for_bit(task_id: str) -> None:
    first = random_episode(make_task(task_id), seed=11)
    again_task = make_task(task_id)
    random_episode(again_task, seed=5)  # a used env re-seeded gives the same episode as a fresh one
    again = random_episode(again_task, seed=11)
    other = random_episode(make_task(task_id), seed=12)
    assert len(first) == len(again) == 26
    for (obs_a, state_a, rew_a), (obs_b, state_b, rew_b) in zip(first, again):
        assert obs_a.tobytes() == obs_b.tobytes() and state_a.tobytes() == state_b.tobytes() and rew_a == rew_b
    assert first[0][0].tobytes() != other[0][0].tobytes()


def test_random_prey_is_seeded_too() -> None:
    runs = [random_episode(make_task("tag-2", prey_policy="random"), seed=3) for _ in range(2)]
    assert all(a[1].tobytes() == b[1].tobytes() for a, b in zip(*runs))
    # The random prey is not the flee policy: from the same start and predator actions, the episodes part.
    heuristic = random_episode(make_task("tag-2", prey_policy="heuristic"), seed=3)
    assert runs[0][0][1].tobytes() == heuristic[0][1].tobytes()
    assert any(a[1].tobytes() != b[1].tobytes() for a, b in zip(runs[0], heuristic))


def test_gym_env_same_seed_same_episode() -> None:
    def play(env: gym.Env) -> list[bytes]:
        frames = [env.reset(seed=8)[0].tobytes()]
        frames += [env.step(action)[0].tobytes() for action in [0, 1, 2, 3, 4] * 5]
        return frames

    assert play(gym.make("spread-1")) == play(gym.make("spread-1"))
    assert play(gym.make("tag-1")) == play(gym.make("tag-1"))


# --- tag: the scripted prey --------------------------------------------------------------------


def test_tag_prey_is_not_an_agent_and_starts_like_simple_tag() -> None:
    task = make_task("tag-3")
    assert task.parallel_env.possible_agents == ["adversary_0", "adversary_1", "adversary_2"]
    obs, _, _ = task.reset(seed=3)
    shipped = simple_tag.parallel_env(num_adversaries=3)
    shipped_obs, _ = shipped.reset(seed=3)
    # Same draws in the same order, same observation layout as a simple_tag adversary.
    for i in range(3):
        np.testing.assert_array_equal(obs[i], shipped_obs[f"adversary_{i}"])


def test_tag_catch_pays_ten_to_every_predator() -> None:
    task = make_task("tag-3")
    task.reset(seed=0)
    world = task.parallel_env.unwrapped.world
    for i, predator in enumerate(world.agents):
        predator.state.p_pos = np.array([-0.6 + 0.6 * i, 0.7])
        predator.state.p_vel = np.zeros(2)
    world.prey.state.p_pos = np.array([0.6, 0.65])  # touches predator 2 only (0.05 < 0.075 + 0.05)
    world.prey.state.p_vel = np.zeros(2)
    for k, landmark in enumerate(world.landmarks):
        landmark.state.p_pos = np.array([-0.5 + k, -0.7])
    # Positions move with the old (zero) velocity this step, so the catch holds when rewards are computed.
    _, _, reward, _, _, info = task.step([0, 0, 0])
    np.testing.assert_array_equal(info["agent_rewards"], [10.0, 10.0, 10.0])
    assert reward == 30.0


def _lone_prey_world(prey_pos: list[float], predator_pos: list[float]) -> tuple[object, object]:
    world = PreyTagScenario().make_world(num_predators=1, num_obstacles=0)
    for entity, pos in ((world.prey, prey_pos), (world.agents[0], predator_pos)):
        entity.state.p_pos = np.array(pos)
        entity.state.p_vel = np.zeros(2)
    return world.prey, world


def test_flee_policy_moves_away_from_the_predator() -> None:
    # Two steps ahead the prey is at 0.04 * direction: left 0.54 from the predator, no-op 0.5,
    # up/down 0.5016, right 0.46. Move 1 is "left", scaled by the prey's acceleration 4.
    prey, world = _lone_prey_world([0.0, 0.0], [0.5, 0.0])
    np.testing.assert_allclose(flee_policy(prey, world).u, [-4.0, 0.0])


def test_flee_policy_turns_back_at_the_edge() -> None:
    # Prey at x = 0.95, predator at x = 0.5: scores are distance minus the boundary penalty 10 (x - 0.9):
    # left 0.41 - 0.1 = 0.31, no-op 0.45 - 0.5, up/down 0.4518 - 0.5, right 0.49 - 0.9.
    prey, world = _lone_prey_world([0.95, 0.0], [0.5, 0.0])
    np.testing.assert_allclose(flee_policy(prey, world).u, [-4.0, 0.0])


def _final_prey_distance(prey_policy: str, seed: int) -> float:
    task = make_task("tag-3", prey_policy=prey_policy, episode_limit=100)
    rng = np.random.default_rng(seed)
    task.reset(seed=seed)
    done = False
    while not done:
        *_, terminated, truncated, _ = task.step(rng.integers(5, size=3))
        done = terminated or truncated
    world = task.parallel_env.unwrapped.world
    return min(float(np.linalg.norm(p.state.p_pos - world.prey.state.p_pos)) for p in world.agents)


def test_heuristic_prey_ends_farther_from_random_predators_than_a_random_prey() -> None:
    seeds = range(8)
    heuristic = np.mean([_final_prey_distance("heuristic", seed) for seed in seeds])
    random = np.mean([_final_prey_distance("random", seed) for seed in seeds])
    assert heuristic > random + 0.2, (heuristic, random)


# --- reference ---------------------------------------------------------------------------------


def test_reference_2_is_simple_reference_as_shipped() -> None:
    task = make_task("reference-2")
    assert isinstance(task.parallel_env.unwrapped, simple_reference.raw_env)
    assert len(task.parallel_env.unwrapped.world.landmarks) == 3


def test_reference_5_has_7_landmarks_and_a_ring_of_targets() -> None:
    task = make_task("reference-5")
    task.reset(seed=0)
    world = task.parallel_env.unwrapped.world
    assert len(world.agents) == 5 and len(world.landmarks) == 7
    assert [agent.goal_a.name for agent in world.agents] == ["agent_1", "agent_2", "agent_3", "agent_4", "agent_0"]
    obs, _, _ = task.reset(seed=0)
    for i, agent in enumerate(world.agents):
        np.testing.assert_allclose(obs[i, 26:29], agent.goal_b.color)  # colour of the listener's target


def _reference_5_at_targets(overlap: bool) -> tuple[float, np.ndarray]:
    """Every agent on its own target landmark; agents 0 and 3 overlap iff ``overlap``."""
    task = make_task("reference-5")
    task.reset(seed=0)
    world = task.parallel_env.unwrapped.world
    for i, agent in enumerate(world.agents):
        agent.goal_b = world.landmarks[(i + 1) % 5]  # agent i + 1's target is landmark i + 1
    spots = {0: [0.0, 0.0], 1: [0.5, 0.5], 2: [-0.5, 0.5], 3: [0.02 if overlap else 0.6, 0.0], 4: [0.5, -0.5]}
    for i, agent in enumerate(world.agents):
        world.landmarks[i].state.p_pos = np.array(spots[i])
        agent.state.p_pos = np.array(spots[i])
        agent.state.p_vel = np.zeros(2)
    _, _, reward, _, _, info = task.step(np.zeros(5, dtype=np.int64))
    return reward, info["agent_rewards"]


def test_reference_collision_costs_minus_one() -> None:
    reward, agent_rewards = _reference_5_at_targets(overlap=False)
    assert reward == 0.0  # every listener on its target, no collision, all inside the window
    reward, agent_rewards = _reference_5_at_targets(overlap=True)
    assert reward == pytest.approx(-2.0)  # agents 0 and 3 overlap: -1 each
    # local_ratio 0.5: 0.5 * own local reward + 0.5 * mean local reward (-2 / 5).
    np.testing.assert_allclose(agent_rewards, [-0.7, -0.2, -0.2, -0.7, -0.2])


def test_window_penalty_is_distance_to_the_nearest_side() -> None:
    assert window_penalty(np.array([0.99, -0.5])) == 0.0
    assert window_penalty(np.array([1.3, 0.0])) == pytest.approx(0.3)
    assert window_penalty(np.array([-0.2, -1.25])) == pytest.approx(0.25)
    assert window_penalty(np.array([1.3, -1.4])) == pytest.approx(0.5)  # corner: sqrt(0.3^2 + 0.4^2)


# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("task_id", "message"),
    [
        ("sprd-3", "unknown task family 'sprd'"),
        ("spread", "has no N"),
        ("spread-", "has no N"),
        ("spread-0", "N must be a positive integer, got '0'"),
        ("spread-x", "N must be a positive integer, got 'x'"),
        ("spread-03", "N must be a positive integer"),
        ("spread-65", "N=65 is out of range"),
        ("tag-17", "N=17 is out of range"),
        ("reference-1", "N=1 is out of range"),
    ],
)
def test_bad_task_id(task_id: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as error:
        make_task(task_id)
    family = task_id.split("-")[0]
    expected = {"spread": "spread-N (N in 1..64)", "tag": "tag-N (N in 1..16)", "reference": "reference-N (N in 2..16)"}
    assert expected.get(family, expected["spread"]) in str(error.value)
    if family == "sprd":
        assert all(fmt in str(error.value) for fmt in expected.values())


def test_task_id_must_be_a_string() -> None:
    with pytest.raises(TypeError, match="spread-N"):
        make_task(3)  # type: ignore[arg-type]


def test_unknown_override_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="unknown override") as error:
        make_task("tag-3", local_ratio=0.5)
    assert "['episode_limit', 'prey_policy', 'render_mode', 'reward']" in str(error.value)
    with pytest.raises(ValueError, match=r"\['colour'\].*'local_ratio'"):
        make_task("spread-3", colour="red")


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"reward": "max"}, "reward must be one of"),
        ({"episode_limit": 0}, "episode_limit must be a positive int"),
        ({"episode_limit": 2.5}, "episode_limit must be a positive int"),
        ({"local_ratio": 1.5}, r"local_ratio must be a number in \[0, 1\]"),
        ({"render_mode": "human"}, "render_mode must be one of"),
    ],
)
def test_bad_override_value(overrides: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_task("spread-3", **overrides)


def test_bad_prey_policy() -> None:
    with pytest.raises(ValueError, match="prey_policy must be one of"):
        make_task("tag-2", prey_policy="lazy")


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        ([0, 1], r"shape \(3,\), got \(2,\)"),
        ([[0], [1], [2]], r"shape \(3,\), got \(3, 1\)"),
        (0, r"shape \(3,\), got \(\)"),
        ([0, 1, 5], r"in \[0, 5\), got \[0, 1, 5\]"),
        ([-1, 0, 0], r"in \[0, 5\), got \[-1, 0, 0\]"),
        ([0.0, 1.0, 2.0], "must be integers, got dtype float64"),
        ([True, False, True], "must be integers, got dtype bool"),
    ],
)
def test_bad_actions(actions: object, message: str) -> None:
    task = make_task("spread-3")
    task.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        task.step(actions)


def test_bad_gym_action() -> None:
    env = gym.make("spread-1").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"in \[0, 5\)"):
        env.step(7)
    with pytest.raises(ValueError, match="one integer action"):
        env.step([1, 2])


def test_bad_seed() -> None:
    with pytest.raises(ValueError, match="seed must be a non-negative int"):
        make_task("spread-3").reset(seed=-1)


def test_render_needs_rgb_array_mode() -> None:
    task = make_task("spread-3", render_mode=None)
    task.reset(seed=0)
    with pytest.raises(RuntimeError, match="render_mode='rgb_array'"):
        task.render()
