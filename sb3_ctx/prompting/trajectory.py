"""The common currency of the prompting core: one finished episode, and one route picked for the predictor."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """
    One finished episode, for one or more agents.

    :param obs: Per-agent observations ``[T + 1, n_agents, obs_dim]`` (the last one follows the last action).
    :param state: Global states ``[T + 1, state_dim]``; the concatenated observations when the task has none.
    :param actions: Joint actions ``[T, n_agents]`` (integers).
    :param rewards: Team rewards ``[T]``.
    :param terminated: Whether the episode ended in a terminal state (``False`` for a time-limit truncation).
    :param avail_actions: The available actions in every state ``[T + 1, n_agents, n_actions]`` (bool), for tasks
        with action masks; ``None`` when every action is always available.
    :param prompted: Optional booleans ``[T, n_agents]``: where the agent's action was the contextual
        predictor's (``None``: nowhere).
    """

    obs: np.ndarray
    state: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    avail_actions: np.ndarray | None = None
    prompted: np.ndarray | None = None

    def __post_init__(self) -> None:
        obs = np.asarray(self.obs, dtype=np.float32)
        state = np.asarray(self.state, dtype=np.float32)
        actions = np.asarray(self.actions)
        rewards = np.asarray(self.rewards, dtype=np.float32)
        if rewards.ndim != 1 or len(rewards) == 0:
            raise ValueError(f"Trajectory.rewards must have shape [T] with T >= 1, got {rewards.shape}")
        steps = len(rewards)
        if obs.ndim != 3 or obs.shape[0] != steps + 1:
            raise ValueError(
                f"Trajectory.obs must have shape [T + 1, n_agents, obs_dim] = [{steps + 1}, n, d], got {obs.shape}"
            )
        n_agents = obs.shape[1]
        if state.ndim != 2 or state.shape[0] != steps + 1:
            raise ValueError(
                f"Trajectory.state must have shape [T + 1, state_dim] = [{steps + 1}, s], got {state.shape}"
            )
        if actions.shape != (steps, n_agents):
            raise ValueError(
                f"Trajectory.actions must have shape [T, n_agents] = [{steps}, {n_agents}], got {actions.shape}"
            )
        if not np.issubdtype(actions.dtype, np.integer) and not np.all(np.mod(actions, 1) == 0):
            raise ValueError("Trajectory.actions must hold integer action indices")
        if self.avail_actions is not None:
            avail = np.asarray(self.avail_actions, dtype=bool)
            if avail.ndim != 3 or avail.shape[:2] != (steps + 1, n_agents):
                raise ValueError(
                    f"Trajectory.avail_actions must have shape [T + 1, n_agents, n_actions] = "
                    f"[{steps + 1}, {n_agents}, k], got {avail.shape}"
                )
            object.__setattr__(self, "avail_actions", avail)
        object.__setattr__(self, "obs", obs)
        object.__setattr__(self, "state", state)
        object.__setattr__(self, "actions", actions.astype(np.int64))
        object.__setattr__(self, "rewards", rewards)
        object.__setattr__(self, "terminated", bool(self.terminated))
        if self.prompted is not None:
            prompted = np.asarray(self.prompted, dtype=bool)
            if prompted.shape != actions.shape:
                raise ValueError(
                    f"Trajectory.prompted must have the shape of actions {actions.shape}, got {prompted.shape}"
                )
            object.__setattr__(self, "prompted", prompted)

    @property
    def length(self) -> int:
        """Number of transitions ``T``."""
        return len(self.rewards)

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return self.obs.shape[1]

    @property
    def obs_dim(self) -> int:
        """Size of one agent's observation."""
        return self.obs.shape[2]

    @property
    def state_dim(self) -> int:
        """Size of the global state."""
        return self.state.shape[1]

    def returns(self, gamma: float) -> np.ndarray:
        """
        Discounted return from every step to the end: ``G_t = r_t + gamma * G_{t+1}``.

        :param gamma: Discount factor.
        :return: ``[T]`` array; ``returns(gamma)[0]`` is the episode's discounted return.
        """
        out = np.empty(self.length, dtype=np.float64)
        running = 0.0
        for t in range(self.length - 1, -1, -1):
            running = float(self.rewards[t]) + gamma * running
            out[t] = running
        return out

    def episode_return(self) -> float:
        """Undiscounted sum of the team rewards."""
        return float(self.rewards.sum(dtype=np.float64))


@dataclass(frozen=True)
class Route:
    """
    A path of the tree (or a pool trajectory) from depth 0 to a leaf, what the predictor trains on.

    :param obs: Per-agent observations at depths ``0 .. L - 1``: ``[L, n_agents, obs_dim]``.
    :param actions: Joint actions taken at those depths: ``[L, n_agents]``.
    :param next_obs: Per-agent observations at depths ``1 .. L``: ``[L, n_agents, obs_dim]``.
    :param rewards: Team rewards of those transitions: ``[L]``.
    """

    obs: np.ndarray
    actions: np.ndarray
    next_obs: np.ndarray
    rewards: np.ndarray

    def __post_init__(self) -> None:
        obs = np.asarray(self.obs, dtype=np.float32)
        next_obs = np.asarray(self.next_obs, dtype=np.float32)
        actions = np.asarray(self.actions, dtype=np.int64)
        rewards = np.asarray(self.rewards, dtype=np.float32)
        if obs.ndim != 3 or obs.shape[0] == 0:
            raise ValueError(f"Route.obs must have shape [L, n_agents, obs_dim] with L >= 1, got {obs.shape}")
        if next_obs.shape != obs.shape:
            raise ValueError(f"Route.next_obs must have the shape of obs {obs.shape}, got {next_obs.shape}")
        if actions.shape != obs.shape[:2]:
            raise ValueError(f"Route.actions must have shape {obs.shape[:2]}, got {actions.shape}")
        if rewards.shape != obs.shape[:1]:
            raise ValueError(f"Route.rewards must have shape {obs.shape[:1]}, got {rewards.shape}")
        object.__setattr__(self, "obs", obs)
        object.__setattr__(self, "next_obs", next_obs)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "rewards", rewards)

    @property
    def length(self) -> int:
        """Number of transitions along the route."""
        return len(self.rewards)

    @classmethod
    def from_trajectory(cls, trajectory: Trajectory) -> Route:
        """The whole of a trajectory as a route (what the pool variant trains on)."""
        return cls(
            obs=trajectory.obs[:-1],
            actions=trajectory.actions,
            next_obs=trajectory.obs[1:],
            rewards=trajectory.rewards,
        )
