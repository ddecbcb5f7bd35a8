"""The vector backend (``make_vec_task``) against mpe2: whole episodes, auto-resets, random cases and bad input."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from sb3_ctx import make_vec_task
from sb3_ctx.envs import MultiAgentTask, make_task
from sb3_ctx.envs.tag import PREY_POLICIES
from sb3_ctx.envs.vector import Mpe2VecTask, VecMultiAgentTask, VectorMPETask

ATOL = 1e-5


def chase_actions(obs: np.ndarray, task_id: str, n_actions: int, rng: np.random.Generator) -> np.ndarray:
    """
    Actions that make contacts happen: every agent heads for one point (spread: landmark 0, tag: the prey),
    with some random moves mixed in; reference agents act at random (they speak and move).

    :param obs: ``[n_envs, n_agents, obs_dim]``.
    :param task_id: The task.
    :param n_actions: Actions per agent.
    :param rng: For the random moves.
    :return: int ``[n_envs, n_agents]``.
    """
    family = task_id.split("-")[0]
    random = rng.integers(n_actions, size=obs.shape[:2])
    if family == "reference":
        return random
    # spread: landmark 0 follows vel, pos; tag: the prey's relative position is 4 entries from the end.
    target = obs[..., 4:6] if family == "spread" else obs[..., -4:-2]
    horizontal = np.where(target[..., 0] < 0, 1, 2)
    vertical = np.where(target[..., 1] < 0, 3, 4)
    greedy = np.where(np.abs(target[..., 0]) > np.abs(target[..., 1]), horizontal, vertical)
    return np.where(rng.random(obs.shape[:2]) < 0.2, random, greedy)


def assert_close(got: Any, want: Any, what: str) -> None:
    """Same shape and dtype, values within :data:`ATOL`."""
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape, f"{what}: shape {got.shape} != {want.shape}"
    assert got.dtype == want.dtype, f"{what}: dtype {got.dtype} != {want.dtype}"
    np.testing.assert_allclose(got.astype(np.float64), want.astype(np.float64), rtol=0, atol=ATOL, err_msg=what)


def play_against_tasks(
    task_id: str, n_envs: int, seed: int, steps: int, policy: str = "chase", **overrides: Any
) -> int:
    """
    Step a vector task and ``n_envs`` ``make_task`` tasks (seeded ``seed + b``, reset with ``seed=None`` when
    an episode ends) with the same actions, comparing everything they return.

    :return: How many episode ends were compared, how many touching pairs of colliders (contact forces) and
        how many positive team rewards (tag's catches) the vector task went through.
    """
    vec = make_vec_task(task_id, n_envs, **overrides)
    tasks = [make_task(task_id, render_mode=None, **overrides) for _ in range(n_envs)]
    assert (vec.n_agents, vec.obs_dim, vec.state_dim, vec.n_actions) == (
        tasks[0].n_agents,
        tasks[0].obs_dim,
        tasks[0].state_dim,
        tasks[0].n_actions,
    )
    obs, state, infos = vec.reset(seed=seed)
    firsts = [task.reset(seed=seed + env) for env, task in enumerate(tasks)]
    assert infos == [{}] * n_envs
    assert_close(obs, np.stack([f[0] for f in firsts]), "reset obs")
    assert_close(state, np.stack([f[1] for f in firsts]), "reset state")
    rng = np.random.default_rng(seed)
    ends = contacts = positive = 0
    assert isinstance(vec, VectorMPETask)
    bodies = vec.scenario.world.bodies
    colliders = np.flatnonzero(bodies.collide)
    reach = bodies.size[colliders, None] + bodies.size[None, colliders]
    for t in range(steps):
        if policy == "chase":
            actions = chase_actions(obs, task_id, vec.n_actions, rng)
        else:
            actions = rng.integers(vec.n_actions, size=obs.shape[:2])
        obs, state, rewards, terminated, truncated, infos = vec.step(actions)
        positions = vec.scenario.world.pos[:, colliders]
        gaps = np.linalg.norm(positions[:, :, None] - positions[:, None, :], axis=3)
        contacts += int(np.triu(gaps < reach, k=1).sum())
        positive += int((rewards > 0).sum())
        for env, task in enumerate(tasks):
            where = f"{task_id} env {env} step {t}"
            t_obs, t_state, t_reward, t_term, t_trunc, t_info = task.step(actions[env])
            assert (bool(terminated[env]), bool(truncated[env])) == (t_term, t_trunc), where
            assert rewards[env] == pytest.approx(t_reward, abs=ATOL), where
            assert_close(infos[env]["agent_rewards"], t_info["agent_rewards"], f"{where} agent rewards")
            if t_term or t_trunc:
                ends += 1
                assert_close(infos[env]["terminal_observation"], t_obs, f"{where} terminal obs")
                assert_close(infos[env]["terminal_state"], t_state, f"{where} terminal state")
                assert infos[env]["TimeLimit.truncated"] is (t_trunc and not t_term)
                t_obs, t_state, _ = task.reset()  # continues the task's generator
            else:
                assert "terminal_observation" not in infos[env], where
            assert_close(obs[env], t_obs, f"{where} obs")
            assert_close(state[env], t_state, f"{where} state")
    return ends, contacts, positive


# --- fidelity: whole episodes, resets and auto-resets -----------------------------------------------


@pytest.mark.parametrize(
    ("task_id", "n_envs"),
    [("spread-1", 3), ("spread-3", 3), ("spread-10", 2), ("tag-3", 3), ("reference-2", 3), ("reference-5", 3)],
)
def test_episodes_match_make_task(task_id: str, n_envs: int) -> None:
    # Two and a half episodes: the seeded reset, two auto-resets, with contacts (and catches) along the way.
    ends, contacts, positive = play_against_tasks(task_id, n_envs, seed=5, steps=62)
    assert ends == 2 * n_envs
    assert contacts > 0 or task_id in ("spread-1", "reference-2")  # nothing collides there
    assert positive > 0 or not task_id.startswith("tag")


@pytest.mark.parametrize("task_id", ["spread-3", "tag-3", "reference-5"])
def test_episodes_match_make_task_random_actions(task_id: str) -> None:
    assert play_against_tasks(task_id, 2, seed=17, steps=30, policy="random")[0] == 2


@pytest.mark.parametrize("prey_policy", sorted(PREY_POLICIES))
def test_every_prey_policy_plays_as_on_the_mpe2_backend(prey_policy: str) -> None:
    """The random prey draws from each env's own generator; the flee policy reads the same state."""
    assert play_against_tasks("tag-2", 3, seed=2, steps=30, prey_policy=prey_policy)[0] == 3


def test_property_random_tasks_match_the_mpe2_backend() -> None:
    """Random families, N, n_envs, seeds, overrides and actions: the vector backend plays the mpe2 backend."""
    rng = np.random.default_rng(2024)
    cases = [("spread", 1, 12), ("tag", 1, 6), ("reference", 2, 7)] * 3
    for family, n_min, n_max in cases:
        task_id = f"{family}-{int(rng.integers(n_min, n_max + 1))}"
        overrides: dict[str, Any] = {
            "episode_limit": int(rng.integers(1, 9)),
            "reward": str(rng.choice(["sum", "mean"])),
        }
        if family == "tag":
            overrides["prey_policy"] = str(rng.choice(["heuristic", "random"]))
        else:
            overrides["local_ratio"] = float(rng.choice([0.0, 0.5, 1.0, rng.random()]))
        n_envs, seed = int(rng.integers(1, 5)), int(rng.integers(0, 2**31))
        vec, ref = make_vec_task(task_id, n_envs, **overrides), make_vec_task(task_id, n_envs, "mpe2", **overrides)
        case = f"{task_id} n_envs={n_envs} seed={seed} {overrides}"
        for got, want in zip(vec.reset(seed=seed)[:2], ref.reset(seed=seed)[:2]):
            assert_close(got, want, f"{case} reset")
        obs = None
        for t in range(int(rng.integers(5, 20))):
            actions = rng.integers(vec.n_actions, size=(n_envs, vec.n_agents))
            if obs is not None and rng.random() < 0.5:
                actions = chase_actions(obs, task_id, vec.n_actions, rng)
            got, want = vec.step(actions), ref.step(actions)
            for k, name in enumerate(("obs", "state", "rewards", "terminated", "truncated")):
                assert_close(got[k], want[k], f"{case} step {t} {name}")
            for got_info, want_info in zip(got[5], want[5]):
                assert got_info.keys() == want_info.keys(), case
                for key in got_info:
                    assert_close(got_info[key], want_info[key], f"{case} step {t} {key}")
            obs = got[0]


def test_unseeded_reset_continues_each_envs_generator() -> None:
    vec = make_vec_task("reference-3", 2)
    tasks = [make_task("reference-3", render_mode=None) for _ in range(2)]
    vec.reset(seed=40)
    for env, task in enumerate(tasks):
        task.reset(seed=40 + env)
    for _ in range(3):
        vec.step(np.ones((2, 3), dtype=np.int64))
    obs, state, _ = vec.reset()
    for env, task in enumerate(tasks):
        t_obs, t_state, _ = task.reset()
        assert_close(obs[env], t_obs, "obs")
        assert_close(state[env], t_state, "state")


def test_first_unseeded_reset_gives_different_envs() -> None:
    obs, _, _ = make_vec_task("spread-2", 3).reset()
    assert obs.shape == (3, 2, 12) and not np.array_equal(obs[0], obs[1])


# --- the interface ---------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["vector", "mpe2"])
def test_shapes_dtypes_and_fresh_arrays(backend: str) -> None:
    vec = make_vec_task("tag-2", 4, backend=backend, episode_limit=2)
    assert isinstance(vec, VecMultiAgentTask)
    assert isinstance(vec, VectorMPETask if backend == "vector" else Mpe2VecTask)
    obs, state, infos = vec.reset(seed=0)
    assert obs.shape == (4, 2, 14) and obs.dtype == np.float32
    assert state.shape == (4, 28) and state.dtype == np.float32 and len(infos) == 4
    assert vec.avail_actions().shape == (4, 2, 5)
    kept = [a.copy() for a in (obs, state)]
    out = vec.step(np.zeros((4, 2), dtype=np.int32))
    first_infos = out[5]
    first_rewards = first_infos[0]["agent_rewards"].copy()
    assert all(np.array_equal(a, b) for a, b in zip((obs, state), kept))  # the reset's arrays are not reused
    obs, state, rewards, terminated, truncated, infos = vec.step(np.full((4, 2), 4, dtype=np.uint8))
    assert rewards.shape == (4,) and rewards.dtype == np.float64
    assert terminated.dtype == bool and truncated.dtype == bool and truncated.all() and not terminated.any()
    assert infos[0]["agent_rewards"].shape == (2,) and infos[0]["agent_rewards"].dtype == np.float64
    assert infos[0]["terminal_observation"].shape == (2, 14) and infos[0]["terminal_state"].shape == (28,)
    assert not np.array_equal(infos[0]["terminal_observation"], obs[0])  # obs is the new episode's first
    np.testing.assert_array_equal(first_infos[0]["agent_rewards"], first_rewards)  # not overwritten
    for env in range(4):
        np.testing.assert_array_equal(infos[env]["terminal_state"], infos[env]["terminal_observation"].reshape(-1))
    np.testing.assert_array_equal(state, obs.reshape(4, -1))


def test_mean_reward_and_local_ratio_overrides() -> None:
    vec = make_vec_task("spread-4", 2, reward="mean", local_ratio=0.0)
    vec.reset(seed=1)
    _, _, rewards, _, _, infos = vec.step(np.zeros((2, 4), dtype=np.int64))
    for env in range(2):
        agent_rewards = infos[env]["agent_rewards"]
        assert rewards[env] == pytest.approx(agent_rewards.mean())
        assert np.all(agent_rewards == agent_rewards[0])  # local_ratio 0: only the shared coverage term


def test_vector_backend_does_not_render_but_mpe2_does() -> None:
    vec = make_vec_task("spread-2", 2)
    vec.reset(seed=0)
    with pytest.raises(NotImplementedError, match="backend='mpe2'"):
        vec.render()
    ref = make_vec_task("spread-2", 2, backend="mpe2")
    ref.reset(seed=0)
    frame = ref.render(1)
    assert frame.dtype == np.uint8 and frame.ndim == 3
    ref.close()
    vec.close()


# --- bad input: the same errors as make_task -------------------------------------------------------


def _error(call: Any) -> BaseException:
    with pytest.raises((ValueError, TypeError)) as error:
        call()
    return error.value


@pytest.mark.parametrize(
    ("task_id", "overrides"),
    [
        ("sprd-3", {}),
        ("spread", {}),
        ("spread-0", {}),
        ("spread-65", {}),
        ("reference-1", {}),
        (3, {}),
        ("tag-3", {"local_ratio": 0.5}),
        ("spread-3", {"reward": "max"}),
        ("spread-3", {"episode_limit": 0}),
        ("spread-3", {"local_ratio": 1.5}),
        ("spread-3", {"render_mode": "human"}),
        ("tag-2", {"prey_policy": "lazy"}),
    ],
)
@pytest.mark.parametrize("backend", ["vector", "mpe2"])
def test_bad_ids_and_overrides_fail_as_make_task(task_id: Any, overrides: dict, backend: str) -> None:
    want = _error(lambda: make_task(task_id, **overrides))
    got = _error(lambda: make_vec_task(task_id, 2, backend=backend, **overrides))
    assert type(got) is type(want) and str(got) == str(want)


@pytest.mark.parametrize(("n_envs", "backend"), [(0, "vector"), (-1, "vector"), (2.0, "vector"), (True, "vector")])
def test_bad_n_envs(n_envs: Any, backend: str) -> None:
    with pytest.raises(ValueError, match="n_envs must be a positive int"):
        make_vec_task("spread-3", n_envs, backend=backend)


def test_bad_backend() -> None:
    with pytest.raises(ValueError, match=r"backend must be one of \('vector', 'mpe2'\)"):
        make_vec_task("spread-3", 2, backend="jax")


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
@pytest.mark.parametrize("backend", ["vector", "mpe2"])
def test_bad_seed_fails_as_make_task(seed: Any, backend: str) -> None:
    want = _error(lambda: make_task("spread-3").reset(seed=seed))
    got = _error(lambda: make_vec_task("spread-3", 2, backend=backend).reset(seed=seed))
    assert type(got) is type(want) and str(got) == str(want)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((2, 2), dtype=np.int64), r"shape \(n_envs, n_agents\) = \(2, 3\), got \(2, 2\)"),
        (np.zeros(3, dtype=np.int64), r"got \(3,\)"),
        (0, r"got \(\)"),
        ([[0, 1, 5], [0, 0, 0]], r"in \[0, 5\), got values in \[0, 5\] \(first bad \[env, agent\]: \[\[0, 2\]\]\)"),
        ([[0, 0, 0], [-1, 0, 0]], r"in \[0, 5\), got values in \[-1, 0\]"),
        (np.zeros((2, 3)), "must be integers, got dtype float64"),
        (np.zeros((2, 3), dtype=bool), "must be integers, got dtype bool"),
    ],
)
@pytest.mark.parametrize("backend", ["vector", "mpe2"])
def test_bad_actions(actions: Any, message: str, backend: str) -> None:
    vec = make_vec_task("spread-3", 2, backend=backend)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        vec.step(actions)


@pytest.mark.parametrize("backend", ["vector", "mpe2"])
def test_step_before_reset_is_an_error(backend: str) -> None:
    with pytest.raises(RuntimeError, match="call reset"):
        make_vec_task("spread-3", 2, backend=backend).step(np.zeros((2, 3), dtype=np.int64))


def test_tasks_are_the_suites() -> None:
    # The mpe2 backend is literally make_task's tasks, one per env.
    ref = make_vec_task("reference-3", 2, backend="mpe2", episode_limit=4)
    assert isinstance(ref, Mpe2VecTask) and all(isinstance(task, MultiAgentTask) for task in ref.tasks)
    assert all(task.episode_limit == 4 for task in ref.tasks)
