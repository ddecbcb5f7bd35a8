"""The interface of a batch of ``n_envs`` suite tasks that reset themselves (SB3's VecEnv convention)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from sb3_ctx.envs.task import checked_seed

VecReset = tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]
VecStep = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]
#: The seed check of ``make_task``'s tasks (the same message).
check_seed = checked_seed


class VecMultiAgentTask(ABC):
    """
    ``n_envs`` copies of one task of the suite, stepped together.

    Env ``b`` of a batch reset with seed ``s`` plays the episode of ``make_task(task_id)`` reset with
    seed ``s + b``. An env whose episode ends resets itself at once: :meth:`step` returns the new
    episode's first observation and state, and the last ones in ``infos[b]["terminal_observation"]``
    and ``infos[b]["terminal_state"]`` (with ``infos[b]["TimeLimit.truncated"]``, as SB3's VecEnvs).

    :param task_id: e.g. ``"spread-3"``.
    :param n_envs: Envs in the batch.
    :param n_agents: Agents per env.
    :param obs_dim: Size of one agent's observation.
    :param n_actions: Discrete actions per agent.
    :param episode_limit: Steps per episode.
    :param reward: ``"sum"`` or ``"mean"`` of the agents' rewards as the team reward.
    :param backend: ``"vector"`` or ``"mpe2"``.
    """

    #: Whether some actions are ever unavailable (:meth:`avail_actions` says which, and where an episode ended
    #: ``infos[b]["terminal_avail_actions"]`` has its last state's); learners skip masking where this is False.
    has_action_masks = False

    def __init__(
        self,
        task_id: str,
        n_envs: int,
        n_agents: int,
        obs_dim: int,
        n_actions: int,
        episode_limit: int,
        reward: str,
        backend: str,
    ) -> None:
        self.task_id = task_id
        self.n_envs = n_envs
        self.n_agents = n_agents
        self.obs_dim = obs_dim
        self.state_dim = n_agents * obs_dim
        self.n_actions = n_actions
        self.episode_limit = episode_limit
        self.reward_mode = reward
        self.backend = backend
        self._started = False

    @abstractmethod
    def reset(self, seed: int | None = None) -> VecReset:
        """
        Start an episode in every env.

        :param seed: Env ``b`` is seeded with ``seed + b``; ``None`` continues each env's generator
            (fresh, unpredictable ones on the first reset).
        :return: ``obs`` float32 ``[n_envs, n_agents, obs_dim]``, ``state`` float32 ``[n_envs, state_dim]``,
            ``infos`` (one empty dict per env).
        """

    @abstractmethod
    def step(self, actions: Any) -> VecStep:
        """
        Apply one joint action in every env; envs whose episode ends reset themselves.

        :param actions: int ``[n_envs, n_agents]``, each in ``[0, n_actions)``.
        :return: ``obs``, ``state``, the team rewards float64 ``[n_envs]``, ``terminated`` and ``truncated``
            bool ``[n_envs]``, and ``infos``: per env ``"agent_rewards"`` (float64 ``[n_agents]``), plus, where
            the episode ended, ``"terminal_observation"``, ``"terminal_state"`` and ``"TimeLimit.truncated"`` (and
            ``"terminal_avail_actions"`` with :attr:`has_action_masks`).
        """

    def _check_actions(self, actions: Any) -> np.ndarray:
        """
        :param actions: What :meth:`step` got.
        :return: The actions as an int array ``[n_envs, n_agents]``.
        :raises RuntimeError: Before the first :meth:`reset`.
        :raises ValueError: A wrong shape, a non-integer dtype or an action out of range.
        """
        if not self._started:
            raise RuntimeError(f"{self.task_id}: the envs have not been reset yet; call reset() first")
        acts = np.asarray(actions)
        if acts.shape != (self.n_envs, self.n_agents):
            raise ValueError(
                f"{self.task_id}: actions must have shape (n_envs, n_agents) = ({self.n_envs}, {self.n_agents}), "
                f"got {acts.shape}"
            )
        if acts.dtype.kind not in "iu":
            raise ValueError(f"{self.task_id}: actions must be integers, got dtype {acts.dtype}")
        low, high = int(acts.min()), int(acts.max())
        if low < 0 or high >= self.n_actions:
            bad = np.argwhere((acts < 0) | (acts >= self.n_actions))[:5].tolist()
            raise ValueError(
                f"{self.task_id}: actions must be in [0, {self.n_actions}), got values in [{low}, {high}] "
                f"(first bad [env, agent]: {bad})"
            )
        return acts

    @staticmethod
    def _end_infos(
        infos: list[dict[str, Any]],
        envs: np.ndarray,
        obs: np.ndarray,
        state: np.ndarray,
        terminated: np.ndarray,
    ) -> None:
        """Record the last observation and state of the episodes of ``envs`` (``obs``, ``state``: their rows)."""
        for k, env in enumerate(envs.tolist()):
            infos[env]["terminal_observation"] = obs[k]
            infos[env]["terminal_state"] = state[k]
            infos[env]["TimeLimit.truncated"] = not bool(terminated[env])

    def avail_actions(self) -> np.ndarray:
        """:return: int8 ``[n_envs, n_agents, n_actions]`` of ones: every MPE action is always available."""
        return np.ones((self.n_envs, self.n_agents, self.n_actions), dtype=np.int8)

    def render(self) -> np.ndarray:
        """:raises NotImplementedError: Only the ``"mpe2"`` backend renders."""
        raise NotImplementedError(
            f"{self.task_id}: the {self.backend!r} backend does not render; use backend='mpe2' "
            f"(render(env_index)) or make_task({self.task_id!r}).render()"
        )

    def close(self) -> None:
        """Release the envs (nothing to release by default)."""
        return

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({self.task_id!r}, n_envs={self.n_envs}, n_agents={self.n_agents}, "
            f"obs_dim={self.obs_dim}, n_actions={self.n_actions}, episode_limit={self.episode_limit})"
        )
