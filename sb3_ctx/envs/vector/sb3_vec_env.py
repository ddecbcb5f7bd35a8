"""A single-agent task batch (``make_vec_task``) as a Stable-Baselines3 ``VecEnv``, for DRQN and PromptedDRQN."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from sb3_ctx.envs.vector.base import VecMultiAgentTask


class SingleAgentVecEnv(VecEnv):
    """
    ``n_envs`` copies of a one-agent task (``spread-1``, ``tag-1``) stepped together, as SB3's ``VecEnv``.

    Env ``b`` plays exactly the episodes of ``DummyVecEnv`` over ``gym.make(task_id)`` env ``b`` (observations
    ``[n_envs, obs_dim]``, float32; the same seeding: after ``seed(s)`` the next reset seeds env ``b`` with
    ``s + b``, later resets continue each env's generator), to float rounding of the rewards on the
    ``"vector"`` backend. Envs reset themselves when an episode ends, with ``terminal_observation`` and
    ``TimeLimit.truncated`` in their infos. Wrap it in ``VecMonitor`` for SB3's episode statistics.

    :param task_id: A task with one agent, e.g. ``"spread-1"``.
    :param n_envs: Envs.
    :param backend: ``"vector"`` or ``"mpe2"`` (:func:`~sb3_ctx.envs.make_vec_task`; only mpe2 renders).
    :param overrides: Further :func:`~sb3_ctx.envs.make_task` overrides.
    """

    #: No gymnasium spec (no ``TimeLimit``): the batch truncates itself at :attr:`episode_limit`.
    spec = None

    def __init__(self, task_id: str, n_envs: int = 1, backend: str = "vector", **overrides: Any) -> None:
        from sb3_ctx.envs.vector import make_vec_task  # the package imports this module

        task = make_vec_task(task_id, n_envs, backend=backend, **overrides)
        if task.n_agents != 1:
            task.close()
            raise ValueError(f"{task_id} has {task.n_agents} agents; a single-agent VecEnv needs exactly 1")
        self.task: VecMultiAgentTask = task
        self.render_mode = "rgb_array" if backend == "mpe2" else None
        observation_space = spaces.Box(-np.inf, np.inf, shape=(task.obs_dim,), dtype=np.float32)
        super().__init__(n_envs, observation_space, spaces.Discrete(task.n_actions))
        self._actions = np.zeros((n_envs, 1), dtype=np.int64)

    @property
    def episode_limit(self) -> int:
        """Steps after which an episode truncates (what DRQN pads its stored episodes to)."""
        return self.task.episode_limit

    def reset(self) -> VecEnvObs:
        """
        :return: The first observations ``[n_envs, obs_dim]``.
        :raises ValueError: Seeds set that are not ``s, s + 1, ...`` (what :meth:`seed` sets).
        """
        seeds = self._seeds
        first = seeds[0]
        if all(seed is None for seed in seeds):
            first = None
        elif first is None or any(seed != first + env for env, seed in enumerate(seeds)):
            raise ValueError(f"SingleAgentVecEnv seeds env b with s + b (seed(s)); got per-env seeds {seeds}")
        obs, _, infos = self.task.reset(seed=first)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = infos
        return obs[:, 0]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs, 1)

    def step_wait(self) -> VecEnvStepReturn:
        obs, _, rewards, terminated, truncated, infos = self.task.step(self._actions.astype(np.int64, copy=False))
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = info["terminal_observation"][0]
                del info["terminal_state"]
        return obs[:, 0], rewards.astype(np.float32), terminated | truncated, infos

    def close(self) -> None:
        self.task.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """:return: Every env's frame (the ``"mpe2"`` backend renders; the vector one raises)."""
        return [self.task.render(env) for env in range(self.num_envs)]  # type: ignore[call-arg]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """:return: The attribute of this batch (``render_mode``, ``episode_limit``, ...) once per env asked."""
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """:raises AttributeError: The envs of a batch have no attributes of their own to set."""
        raise AttributeError(f"SingleAgentVecEnv cannot set {attr_name!r} per env")

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any):
        """:raises AttributeError: The envs of a batch have no methods of their own."""
        raise AttributeError(f"SingleAgentVecEnv has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """:return: False for every env (no gymnasium wrappers)."""
        return [False for _ in self._get_indices(indices)]
