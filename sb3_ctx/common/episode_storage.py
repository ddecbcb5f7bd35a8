"""Whole-episode storage shared by the DRQN sequence buffer and the multi-agent episode buffer."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_ctx.prompting.trajectory import Trajectory


@dataclass(frozen=True)
class EpisodeBatch:
    """
    Padded episodes ``[batch, time, ...]``, ``time`` being the storage's ``max_length``.

    :param obs: ``[batch, time + 1, n_agents, obs_dim]`` observations (the last step follows the last action).
    :param state: ``[batch, time + 1, state_dim]`` global states.
    :param actions: ``[batch, time, n_agents]`` joint actions.
    :param rewards: ``[batch, time]`` team rewards.
    :param terminated: ``[batch, time]``: True at a step that ended its episode in a terminal state.
    :param filled: ``[batch, time]``: True at the real transitions (the rest is padding).
    :param state_from_obs: ``state`` is a view of ``obs`` (the agents' observations joined), so a reader may take
        the states from its own copy of the observations.
    :param avail_actions: bool ``[batch, time + 1, n_agents, n_actions]`` (all True on padding) for tasks with
        action masks, else ``None``.
    :param prompted: ``[batch, time, n_agents]``: where the contextual predictor chose the agent's action.
    """

    obs: np.ndarray
    state: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    filled: np.ndarray
    state_from_obs: bool = False
    avail_actions: np.ndarray | None = None
    prompted: np.ndarray | None = None


class EpisodeStorage:
    """
    A ring buffer of whole episodes, padded to ``max_length``; the oldest episode is overwritten first.

    Rows ``0 .. len(self) - 1`` of the arrays hold valid episodes. ``n_added`` counts every episode ever
    added, so a reader can tell which episodes are new since it last looked (see :meth:`newest_indices`).

    :param capacity: Number of episodes kept.
    :param max_length: Longest episode, in transitions.
    :param n_agents: Agents per step (1 for a single-agent env).
    :param obs_dim: Per-agent observation size.
    :param state_dim: Global state size.
    :param state_from_obs: The global state is the agents' observations joined (as in every task of the suite):
        it is not stored but read through a view of :attr:`obs`, which halves the memory (and the saved size)
        of a buffer whose observations are most of it; an episode whose state differs is refused.
    :param n_actions: Store every step's action masks (:attr:`avail_actions`, for tasks with masks: the learner's
        next-state maximum honours them); ``None`` (tasks where every action is available) stores none.
    """

    def __init__(
        self,
        capacity: int,
        max_length: int,
        n_agents: int,
        obs_dim: int,
        state_dim: int,
        state_from_obs: bool = False,
        n_actions: int | None = None,
    ) -> None:
        for name, value in (
            ("capacity", capacity),
            ("max_length", max_length),
            ("n_agents", n_agents),
            ("obs_dim", obs_dim),
            ("state_dim", state_dim),
        ):
            if int(value) < 1:
                raise ValueError(f"EpisodeStorage.{name} must be >= 1, got {value}")
        self.capacity = int(capacity)
        self.max_length = int(max_length)
        self.n_agents = int(n_agents)
        self.obs_dim = int(obs_dim)
        self.state_dim = int(state_dim)
        if state_from_obs and self.state_dim != self.n_agents * self.obs_dim:
            raise ValueError(
                f"EpisodeStorage with state_from_obs needs state_dim = n_agents * obs_dim = "
                f"{self.n_agents * self.obs_dim}, got {state_dim}"
            )
        self.obs = np.zeros((capacity, max_length + 1, n_agents, obs_dim), dtype=np.float32)
        self._state = None if state_from_obs else np.zeros((capacity, max_length + 1, state_dim), dtype=np.float32)
        self.actions = np.zeros((capacity, max_length, n_agents), dtype=np.int64)
        self.rewards = np.zeros((capacity, max_length), dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=bool)
        self.lengths = np.zeros(capacity, dtype=np.int64)
        #: bool ``[capacity, max_length + 1, n_agents, n_actions]``; True on padding (no row is all False).
        self.avail_actions = (
            None if n_actions is None else np.ones((capacity, max_length + 1, n_agents, n_actions), bool)
        )
        self.prompted = np.zeros((capacity, max_length, n_agents), dtype=bool)
        self.n_added = 0

    def __len__(self) -> int:
        return min(self.n_added, self.capacity)

    @property
    def state_from_obs(self) -> bool:
        """Whether the states are read from the observations rather than stored (see the class docstring)."""
        return self._state is None

    @property
    def state(self) -> np.ndarray:
        """Global states ``[capacity, max_length + 1, state_dim]`` (with ``state_from_obs``, a view of ``obs``)."""
        if self._state is None:
            return self.obs.reshape(self.capacity, self.max_length + 1, self.state_dim)
        return self._state

    def __setstate__(self, data: dict[str, Any]) -> None:
        # A storage pickled before state_from_obs existed kept its states as the attribute ``state``.
        if "state" in data:
            data = {**data, "_state": data["state"]}
            del data["state"]
        self.__dict__.update({"avail_actions": None, **data})  # and one pickled before action masks had none
        if "prompted" not in data:  # pickled before the per-step prompted flags existed
            self.prompted = np.zeros(self.actions.shape, dtype=bool)

    def add(self, trajectory: Trajectory) -> int:
        """
        Store one finished episode.

        :param trajectory: The episode; its shapes must match the storage's.
        :return: The row it was written to.
        """
        if trajectory.length > self.max_length:
            raise ValueError(f"Episode of length {trajectory.length} exceeds max_length={self.max_length}")
        if trajectory.obs.shape[1:] != (self.n_agents, self.obs_dim) or trajectory.state_dim != self.state_dim:
            raise ValueError(
                f"Episode with obs {trajectory.obs.shape[1:]} and state_dim {trajectory.state_dim} does not fit "
                f"storage with (n_agents, obs_dim) = {(self.n_agents, self.obs_dim)}, state_dim {self.state_dim}"
            )
        steps = trajectory.length
        if self.avail_actions is not None and (
            trajectory.avail_actions is None or trajectory.avail_actions.shape[2] != self.avail_actions.shape[3]
        ):
            raise ValueError(
                f"This EpisodeStorage keeps action masks of {self.avail_actions.shape[3]} actions; the "
                f"episode has {None if trajectory.avail_actions is None else trajectory.avail_actions.shape[2]}"
            )
        if self.state_from_obs and not np.array_equal(trajectory.state, trajectory.obs.reshape(steps + 1, -1)):
            raise ValueError(
                "This EpisodeStorage reads the state from the observations (state_from_obs), but the episode's "
                "state is not its agents' observations joined"
            )
        row = self.n_added % self.capacity
        self.obs[row] = 0.0
        self.actions[row] = 0
        self.rewards[row] = 0.0
        self.obs[row, : steps + 1] = trajectory.obs
        if self._state is not None:
            self._state[row] = 0.0
            self._state[row, : steps + 1] = trajectory.state
        self.actions[row, :steps] = trajectory.actions
        self.prompted[row] = False
        if trajectory.prompted is not None:
            self.prompted[row, :steps] = trajectory.prompted
        self.rewards[row, :steps] = trajectory.rewards
        self.terminated[row] = trajectory.terminated
        self.lengths[row] = steps
        if self.avail_actions is not None:
            self.avail_actions[row] = True
            self.avail_actions[row, : steps + 1] = trajectory.avail_actions
        self.n_added += 1
        return row

    def newest_indices(self, since: int) -> np.ndarray:
        """
        Rows of the episodes added after the first ``since`` ones (at most the ``capacity`` newest).

        :param since: A previous value of ``n_added``.
        """
        first = max(since, self.n_added - self.capacity)
        return np.arange(first, self.n_added, dtype=np.int64) % self.capacity

    def sample_indices(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        """Uniformly random rows of stored episodes, with replacement when fewer than ``batch_size``."""
        size = len(self)
        if size == 0:
            raise ValueError("Cannot sample from an empty EpisodeStorage")
        return rng.choice(size, size=batch_size, replace=size < batch_size)

    def batch(self, indices: np.ndarray) -> EpisodeBatch:
        """Padded episodes for the given rows, cut to the longest among them."""
        indices = np.asarray(indices, dtype=np.int64)
        lengths = self.lengths[indices]
        horizon = int(lengths.max()) if len(indices) else 0
        steps = np.arange(horizon)
        filled = steps[None, :] < lengths[:, None]
        terminated = (steps[None, :] == lengths[:, None] - 1) & self.terminated[indices, None]
        obs = self.obs[indices, : horizon + 1]
        if self._state is None:
            state = obs.reshape(len(indices), horizon + 1, self.state_dim)
        else:
            state = self._state[indices, : horizon + 1]
        return EpisodeBatch(
            obs=obs,
            state=state,
            actions=self.actions[indices, :horizon],
            rewards=self.rewards[indices, :horizon],
            terminated=terminated,
            filled=filled,
            state_from_obs=self._state is None,
            avail_actions=None if self.avail_actions is None else self.avail_actions[indices, : horizon + 1],
            prompted=self.prompted[indices, :horizon],
        )

    def state_dict(self) -> dict[str, Any]:
        """
        Everything needed to restore the storage (used by ``save_replay_buffer`` and resume).

        The arrays are views of the stored rows, not copies: a full replay can be written without holding it
        twice in memory (7.8 GB at spread-50), but they change with the storage, so write them (or copy them)
        before adding more episodes.
        """
        size = len(self)
        data = {
            "shape": (self.capacity, self.max_length, self.n_agents, self.obs_dim, self.state_dim),
            "n_added": self.n_added,
            "state_from_obs": self.state_from_obs,
            "obs": self.obs[:size],
            "actions": self.actions[:size],
            "rewards": self.rewards[:size],
            "terminated": self.terminated[:size],
            "lengths": self.lengths[:size],
            "prompted": self.prompted[:size],
        }
        if self._state is not None:
            data["state"] = self._state[:size]
        if self.avail_actions is not None:
            data["avail_actions"] = self.avail_actions[:size]
        return data

    @property
    def nbytes(self) -> int:
        """Bytes of the storage's arrays: about the size of a saved full buffer (a bound for a partly filled one)."""
        arrays = (self.obs, self._state, self.actions, self.rewards, self.terminated, self.lengths, self.prompted)
        return sum(array.nbytes for array in (*arrays, self.avail_actions) if array is not None)

    @classmethod
    def from_state_dict(cls, data: dict[str, Any], copy: bool = True) -> EpisodeStorage:
        """
        Inverse of :meth:`state_dict` (one saved before ``state_from_obs`` existed has its states, one saved before
        the prompted flags existed reads as never prompted).

        :param data: What :meth:`state_dict` returned, or its arrays as loaded from a file.
        :param copy: Copy the arrays. ``False`` (for arrays nothing else uses, such as freshly loaded ones): an
            array that fills the storage is taken over instead, so a full replay is held once in memory, not twice.
        """
        masks = data.get("avail_actions")
        capacity, max_length, n_agents, obs_dim, state_dim = (int(size) for size in data["shape"])
        storage = cls(
            capacity,
            max_length,
            n_agents,
            obs_dim,
            state_dim,
            state_from_obs=bool(data.get("state_from_obs", False)),
            n_actions=None if masks is None else masks.shape[-1],
        )
        size = len(data["lengths"])
        names = ["obs", "actions", "rewards", "terminated", "lengths"] + ([] if storage.state_from_obs else ["state"])
        names += [] if masks is None else ["avail_actions"]
        names += ["prompted"] if "prompted" in data else []
        for name in names:
            attribute = "_state" if name == "state" else name
            target, saved = getattr(storage, attribute), data[name]
            fits = isinstance(saved, np.ndarray) and saved.shape == target.shape and saved.dtype == target.dtype
            if not copy and fits and saved.flags.writeable and saved.flags.c_contiguous:
                setattr(storage, attribute, saved)
            else:
                target[:size] = saved
        storage.n_added = int(data["n_added"])
        return storage


def join_batches(batches: list[EpisodeBatch]) -> EpisodeBatch:
    """
    Padded batches of one layout (from storages of the same shapes) as one batch, padded to the longest.

    :param batches: At least one batch; all have ``state_from_obs`` alike.
    :return: Their episodes in order.
    """
    if len(batches) == 1:
        return batches[0]
    horizon = max(batch.actions.shape[1] for batch in batches)

    def padded(array: np.ndarray, steps: int, fill: bool | int = 0) -> np.ndarray:
        width = [(0, 0), (0, steps - array.shape[1])] + [(0, 0)] * (array.ndim - 2)
        return np.pad(array, width, constant_values=fill)

    def joined(name: str, steps: int, fill: bool | int = 0) -> np.ndarray:
        return np.concatenate([padded(getattr(batch, name), steps, fill) for batch in batches])

    prompted = None
    if all(batch.prompted is not None for batch in batches):
        prompted = joined("prompted", horizon)
    # Padding keeps every action available, as in the storage.
    avail = None if batches[0].avail_actions is None else joined("avail_actions", horizon + 1, fill=True)
    return EpisodeBatch(
        obs=joined("obs", horizon + 1),
        state=joined("state", horizon + 1),
        actions=joined("actions", horizon),
        rewards=joined("rewards", horizon),
        terminated=joined("terminated", horizon),
        filled=joined("filled", horizon),
        state_from_obs=batches[0].state_from_obs,
        avail_actions=avail,
        prompted=prompted,
    )
