"""A thin array interface over a multi-agent env (a PettingZoo parallel env here): what the runners and DRQN speak."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

REWARD_REDUCTIONS = ("sum", "mean")


def checked_seed(seed: Any) -> int | None:
    """
    :param seed: A seed as :meth:`MultiAgentTask.reset` takes it.
    :return: It as an int, or ``None``.
    :raises ValueError: Not a non-negative int or ``None``.
    """
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
    return None if seed is None else int(seed)


class MultiAgentTask:
    """
    One MPE task as arrays: stacked per-agent observations, a global state and a team reward.

    Every agent must have the same ``Box`` observation space and the same ``Discrete`` action space.
    The global state is the concatenation of the agents' observations (what mpe2's ``state()`` returns,
    without computing the observations twice). An episode that reaches ``episode_limit`` steps ends
    with ``truncated=True, terminated=False``; stepping after the end is an error, not an auto-reset.

    :param task_id: The id it was made from, e.g. ``"spread-3"``.
    :param parallel_env: The PettingZoo parallel env; its ``max_cycles`` must equal ``episode_limit``.
    :param episode_limit: Steps per episode.
    :param reward: ``"sum"`` (default) or ``"mean"`` of the agents' rewards as the team reward.
    """

    #: Whether some actions are ever unavailable (:meth:`avail_actions` then says which); learners skip masking
    #: where this is False.
    has_action_masks = False

    def __init__(self, task_id: str, parallel_env: ParallelEnv, episode_limit: int, reward: str = "sum") -> None:
        agents = list(parallel_env.possible_agents)
        obs_spaces = [parallel_env.observation_space(agent) for agent in agents]
        act_spaces = [parallel_env.action_space(agent) for agent in agents]
        self._setup(task_id, obs_spaces, act_spaces, episode_limit, reward)
        self.parallel_env = parallel_env
        self.agents = agents
        self.render_mode: str | None = parallel_env.render_mode

    def _setup(
        self, task_id: str, obs_spaces: list[Any], act_spaces: list[Any], episode_limit: int, reward: str
    ) -> None:
        """Check the agents' spaces and set the sizes every task has (the state is the observations joined)."""
        if reward not in REWARD_REDUCTIONS:
            raise ValueError(f"reward must be one of {REWARD_REDUCTIONS}, got {reward!r}")
        if not all(isinstance(space, spaces.Box) and space.shape == obs_spaces[0].shape for space in obs_spaces):
            raise ValueError(f"{task_id}: agents must share one Box observation shape, got {obs_spaces}")
        if not all(isinstance(space, spaces.Discrete) and space.n == act_spaces[0].n for space in act_spaces):
            raise ValueError(f"{task_id}: agents must share one Discrete action space, got {act_spaces}")
        self.task_id = task_id
        self.episode_limit = int(episode_limit)
        self.reward_mode = reward
        self.n_agents = len(obs_spaces)
        self.obs_dim = int(obs_spaces[0].shape[0])
        self.state_dim = self.n_agents * self.obs_dim
        self.n_actions = int(act_spaces[0].n)
        self._done = True

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """
        Start an episode.

        :param seed: Seeds the env's generator (the same seed gives the same episode); ``None`` continues it.
        :return: ``obs`` float32 ``[n_agents, obs_dim]``, ``state`` float32 ``[state_dim]``, ``info`` (empty).
        """
        obs_dict, _ = self.parallel_env.reset(seed=checked_seed(seed))
        self._done = False
        flat = np.concatenate([obs_dict[agent] for agent in self.agents])
        return flat.reshape(self.n_agents, self.obs_dim), flat.copy(), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, float, bool, bool, dict[str, Any]]:
        """
        Apply one joint action.

        :param actions: One integer action per agent, shape ``[n_agents]``, each in ``[0, n_actions)``.
        :return: ``obs``, ``state``, the team reward, ``terminated``, ``truncated`` and ``info``
            (``info["agent_rewards"]``: float64 ``[n_agents]``).
        """
        joint = self._joint_actions(actions)
        obs_dict, rew_dict, term_dict, trunc_dict, _ = self.parallel_env.step(dict(zip(self.agents, joint)))
        # One concatenation gives both the stacked observations (a view) and the state (a copy).
        flat = np.concatenate([obs_dict[agent] for agent in self.agents])
        rewards = [rew_dict[agent] for agent in self.agents]
        team_reward = self._team_reward(rewards)
        terminated = any(term_dict.values())
        truncated = not terminated and any(trunc_dict.values())
        self._done = terminated or truncated
        info = {"agent_rewards": np.array(rewards, dtype=np.float64)}
        return flat.reshape(self.n_agents, self.obs_dim), flat.copy(), float(team_reward), terminated, truncated, info

    def _joint_actions(self, actions: Any) -> list[int]:
        """
        :param actions: What :meth:`step` got.
        :return: The actions as python ints (the cheapest range check, and what the envs' own checks want).
        :raises RuntimeError: After the end of an episode.
        :raises ValueError: A wrong shape, a non-integer dtype or an action out of range.
        """
        if self._done:
            raise RuntimeError(f"{self.task_id}: the episode has ended (or never started); call reset() first")
        acts = np.asarray(actions)
        if acts.shape != (self.n_agents,):
            raise ValueError(f"{self.task_id}: actions must have shape ({self.n_agents},), got {acts.shape}")
        if acts.dtype.kind not in "iu":
            raise ValueError(f"{self.task_id}: actions must be integers, got dtype {acts.dtype}: {acts.tolist()}")
        joint = acts.tolist()
        if min(joint) < 0 or max(joint) >= self.n_actions:
            raise ValueError(f"{self.task_id}: actions must be in [0, {self.n_actions}), got {joint}")
        return joint

    def _team_reward(self, rewards: list[float]) -> float:
        """:return: The sum or the mean (``reward_mode``) of the agents' rewards."""
        return sum(rewards) if self.reward_mode == "sum" else sum(rewards) / self.n_agents

    def avail_actions(self) -> np.ndarray:
        """:return: int8 ``[n_agents, n_actions]`` of ones: every MPE action is always available."""
        return np.ones((self.n_agents, self.n_actions), dtype=np.int8)

    def render(self) -> np.ndarray:
        """:return: The current frame, uint8 ``[H, W, 3]`` (needs ``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            raise RuntimeError(f"{self.task_id}: render() needs render_mode='rgb_array', got {self.render_mode!r}")
        return self.parallel_env.render()

    def close(self) -> None:
        """Release the env (mpe2 shuts pygame down)."""
        self.parallel_env.close()

    def __repr__(self) -> str:
        return (
            f"MultiAgentTask({self.task_id!r}, n_agents={self.n_agents}, obs_dim={self.obs_dim}, "
            f"state_dim={self.state_dim}, n_actions={self.n_actions}, episode_limit={self.episode_limit})"
        )
