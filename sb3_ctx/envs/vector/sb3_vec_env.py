"""A single-agent task batch (``make_vec_task``) as a Stable-Baselines3 ``VecEnv``, for DRQN and PromptedDRQN."""

from __future__ import annotations

from collections.abc import Callable, Sequence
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

    The envs are one batched task, so they share their attributes: ``get_attr`` reads the batch's, ``set_attr``
    sets one for every env at once, and ``env_method`` calls the per-env methods of :data:`ENV_METHODS`.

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

    def frame(self, env: int) -> np.ndarray:
        """
        :param env: Which env.
        :return: Its current frame, uint8 ``[H, W, 3]``.
        :raises NotImplementedError: On the ``"vector"`` backend, which does not render (it names ``"mpe2"``).
        """
        if self.task.backend == "mpe2":
            return self.task.render(env)  # type: ignore[call-arg]
        return self.task.render()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """:return: Every env's frame (the ``"mpe2"`` backend renders; the vector one raises)."""
        return [self.frame(env) for env in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """:return: The attribute of this batch (``render_mode``, ``episode_limit``, ...) once per env asked."""
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """
        Set an attribute of the batch, which its envs share (what :meth:`get_attr` then reads for every env).

        :param attr_name: A data attribute (not a method, nor a read-only property such as ``episode_limit``).
        :param value: Its new value.
        :param indices: Every env (``None``, the default): one env's attribute cannot differ from the others'.
        :raises ValueError: ``indices`` that leave an env out.
        :raises AttributeError: A method or a read-only property.
        """
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError(
                f"SingleAgentVecEnv's envs share their attributes: set {attr_name!r} for all envs (indices=None)"
            )
        member = getattr(type(self), attr_name, None)
        if callable(getattr(self, attr_name, None)) or (isinstance(member, property) and member.fset is None):
            raise AttributeError(f"SingleAgentVecEnv cannot set {attr_name!r}: it is a method or a read-only property")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any):
        """
        Call a per-env method of :data:`ENV_METHODS` (``"render"``, ``"get_wrapper_attr"``) for the envs asked.

        :param method_name: The method.
        :param method_args: Its positional arguments.
        :param indices: The envs (all by default).
        :param method_kwargs: Its keyword arguments.
        :return: One result per env asked.
        :raises AttributeError: Any other method, naming the supported ones.
        """
        if method_name not in ENV_METHODS:
            raise AttributeError(
                f"SingleAgentVecEnv has no per-env method {method_name!r}; supported: {sorted(ENV_METHODS)}"
            )
        call = ENV_METHODS[method_name]
        return [call(self, env, *method_args, **method_kwargs) for env in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """:return: False for every env (no gymnasium wrappers)."""
        return [False for _ in self._get_indices(indices)]


#: The per-env methods of :meth:`SingleAgentVecEnv.env_method`: name -> its call for env ``b`` of the batch.
ENV_METHODS: dict[str, Callable[..., Any]] = {
    "render": lambda venv, env: venv.frame(env),
    "get_wrapper_attr": lambda venv, env, name: getattr(venv, name),
}
