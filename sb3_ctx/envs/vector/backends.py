"""The two backends of :func:`~sb3_ctx.envs.vector.make_vec_task`: numpy arrays, and a loop over ``make_task`` tasks."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from sb3_ctx.envs.suite import make_task
from sb3_ctx.envs.task import MultiAgentTask
from sb3_ctx.envs.vector.base import VecMultiAgentTask, VecReset, VecStep, check_seed
from sb3_ctx.envs.vector.scenario import VecScenario


def _np_random(seed: int | None) -> np.random.Generator:
    """The generator mpe2's ``SimpleEnv._seed`` makes from ``seed``."""
    return seeding.np_random(seed)[0]


class VectorMPETask(VecMultiAgentTask):
    """
    The ``"vector"`` backend: ``n_envs`` worlds as numpy arrays, one physics step for all.

    Each env keeps its own generator, seeded and drawn from as mpe2 does, so that env ``b`` plays
    exactly ``make_task``'s episode (to float rounding). It does not render.

    :param task_id: e.g. ``"spread-3"``.
    :param n_envs: Envs in the batch.
    :param scenario: The family's scenario, built for ``n_envs`` worlds.
    :param episode_limit: Steps per episode.
    :param reward: ``"sum"`` or ``"mean"``.
    """

    def __init__(self, task_id: str, n_envs: int, scenario: VecScenario, episode_limit: int, reward: str) -> None:
        super().__init__(
            task_id,
            n_envs,
            scenario.n_agents,
            scenario.obs_dim,
            scenario.n_actions,
            episode_limit,
            reward,
            backend="vector",
        )
        self.scenario = scenario
        self._rngs: list[np.random.Generator] = []
        self._steps = np.zeros(n_envs, dtype=np.int64)

    def reset(self, seed: int | None = None) -> VecReset:
        seed = check_seed(seed)
        if seed is not None:
            self._rngs = [_np_random(seed + env) for env in range(self.n_envs)]
        elif not self._rngs:
            self._rngs = [_np_random(None) for _ in range(self.n_envs)]
        self.scenario.reset_envs(np.arange(self.n_envs), self._rngs)
        self._steps[:] = 0
        self._started = True
        obs = self.scenario.observe().astype(np.float32)
        return obs, obs.reshape(self.n_envs, self.state_dim).copy(), [{} for _ in range(self.n_envs)]

    def step(self, actions: Any) -> VecStep:
        acts = self._check_actions(actions)
        scenario = self.scenario
        scenario.step(acts, self._rngs)
        self._steps += 1
        agent_rewards, obs64 = scenario.outputs()
        obs = obs64.astype(np.float32)
        rewards = agent_rewards.sum(axis=1)
        if self.reward_mode == "mean":
            rewards /= self.n_agents
        truncated = self._steps >= self.episode_limit
        terminated = scenario.terminal() & ~truncated  # mpe2 checks the step limit first
        infos: list[dict[str, Any]] = [{"agent_rewards": row} for row in agent_rewards]
        done = np.flatnonzero(truncated | terminated)
        if len(done):
            last = obs[done]
            self._end_infos(infos, done, last, last.reshape(len(done), self.state_dim).copy(), terminated)
            scenario.reset_envs(done, self._rngs)  # continuing each env's generator
            self._steps[done] = 0
            obs[done] = scenario.observe()[done]
        return obs, obs.reshape(self.n_envs, self.state_dim).copy(), rewards, terminated, truncated, infos


class Mpe2VecTask(VecMultiAgentTask):
    """
    The ``"mpe2"`` backend: the same interface over ``n_envs`` :func:`~sb3_ctx.envs.make_task` tasks (a loop).
    The reference the vector backend is tested against, and the batch of every family without a batched
    implementation (lbf, rware); it renders (:meth:`render`) and stacks the tasks' action masks.

    :param task_id: e.g. ``"spread-3"``.
    :param n_envs: Envs in the batch.
    :param overrides: Passed to every ``make_task``.
    """

    def __init__(self, task_id: str, n_envs: int, **overrides: Any) -> None:
        self._batch([make_task(task_id, **overrides) for _ in range(n_envs)])

    @classmethod
    def from_tasks(cls, tasks: Sequence[MultiAgentTask]) -> Mpe2VecTask:
        """
        Batch tasks made elsewhere (e.g. ``make_task`` with other overrides per env, or test doubles).

        :param tasks: Envs of one task: the same ``n_agents``, ``obs_dim``, ``state_dim``, ``n_actions`` and
            ``episode_limit``; each plays as it would alone, reset with ``seed + b`` and ``None`` after an end.
        :return: The batch (it owns the tasks: :meth:`close` closes them).
        :raises ValueError: No tasks, or tasks of different shapes.
        """
        tasks = list(tasks)
        if not tasks:
            raise ValueError("Mpe2VecTask.from_tasks needs at least one task")
        shapes = {(t.n_agents, t.obs_dim, t.state_dim, t.n_actions, t.episode_limit) for t in tasks}
        if len(shapes) > 1:
            raise ValueError(
                "Batched tasks must share n_agents, obs_dim, state_dim, n_actions and episode_limit, "
                f"got {sorted(shapes)}"
            )
        batch = cls.__new__(cls)
        batch._batch(tasks)
        return batch

    def _batch(self, tasks: list[MultiAgentTask]) -> None:
        self.tasks = tasks
        first = tasks[0]
        super().__init__(
            getattr(first, "task_id", type(first).__name__),
            len(tasks),
            first.n_agents,
            first.obs_dim,
            first.n_actions,
            first.episode_limit,
            getattr(first, "reward_mode", "sum"),
            backend="mpe2",
        )
        self.state_dim = first.state_dim  # a task's own state (SMAX's world state), not always the observations joined
        self.has_action_masks = bool(getattr(first, "has_action_masks", False))

    def reset(self, seed: int | None = None) -> VecReset:
        seed = check_seed(seed)
        results = [task.reset(seed=None if seed is None else seed + env) for env, task in enumerate(self.tasks)]
        self._started = True
        return np.stack([r[0] for r in results]), np.stack([r[1] for r in results]), [{} for _ in self.tasks]

    def step(self, actions: Any) -> VecStep:
        acts = self._check_actions(actions)
        results = []
        for env, task in enumerate(self.tasks):
            obs, state, reward, terminated, truncated, info = task.step(acts[env])
            if terminated or truncated:
                info["terminal_observation"], info["terminal_state"] = obs, state
                info["TimeLimit.truncated"] = not terminated
                if self.has_action_masks:
                    info["terminal_avail_actions"] = task.avail_actions()
                obs, state, _ = task.reset()  # seed None: continues the env's generator
            results.append((obs, state, reward, terminated, truncated, info))
        obs_rows, state_rows, rewards, terminated_flags, truncated_flags, infos = zip(*results)
        return (
            np.stack(obs_rows),
            np.stack(state_rows),
            np.array(rewards, dtype=np.float64),
            np.array(terminated_flags, dtype=bool),
            np.array(truncated_flags, dtype=bool),
            list(infos),
        )

    def avail_actions(self) -> np.ndarray:
        """:return: int8 ``[n_envs, n_agents, n_actions]``: each task's masks in its current state."""
        if not self.has_action_masks:
            return super().avail_actions()
        return np.stack([task.avail_actions() for task in self.tasks])

    def render(self, env_index: int = 0) -> np.ndarray:  # type: ignore[override]
        """
        :param env_index: Which env.
        :return: Its current frame, uint8 ``[H, W, 3]`` (needs ``render_mode="rgb_array"``, the default).
        """
        return self.tasks[env_index].render()

    def close(self) -> None:
        """Close every env."""
        for task in self.tasks:
            task.close()
