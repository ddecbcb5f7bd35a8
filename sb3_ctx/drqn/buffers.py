"""A replay buffer for recurrent Q-learning: it stores whole episodes and samples padded sequences."""

from __future__ import annotations

from typing import Any, NamedTuple, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import BaseBuffer
from stable_baselines3.common.vec_env import VecNormalize

from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.drqn.policies import check_drqn_spaces
from sb3_ctx.prompting.trajectory import Trajectory


class SequenceBufferSamples(NamedTuple):
    """
    A batch of padded sequences, each cut from one stored episode.

    :param observations: ``[batch, time + 1, obs_dim]``; step ``t`` acts on ``observations[:, t]`` and
        bootstraps from ``observations[:, t + 1]``.
    :param actions: ``[batch, time]`` action indices.
    :param rewards: ``[batch, time]``.
    :param dones: ``[batch, time]``, 1.0 only at a true termination (a time-limit truncation bootstraps).
    :param mask: ``[batch, time]``, 1.0 where the TD loss applies (not on burn-in steps or padding).
    """

    observations: th.Tensor
    actions: th.Tensor
    rewards: th.Tensor
    dones: th.Tensor
    mask: th.Tensor


class EpisodeSequenceBuffer(BaseBuffer):
    """
    Replay buffer of whole episodes for DRQN, accepted by SB3 as ``replay_buffer_class``.

    SB3's ``add`` calls arrive one step at a time for all envs; each env's steps are gathered until its
    episode ends and the episode is then committed to an :class:`EpisodeStorage` (one agent, state = obs).
    Capacity is counted in episodes: ``buffer_size // max_episode_length``, the oldest episode going first.
    An episode longer than ``max_episode_length`` is stored in pieces, each a truncated episode.

    Sampling: each stored episode is cut into consecutive chunks of ``sequence_length`` steps (the last
    one may be shorter) and a batch draws chunks uniformly, so every stored step is about equally likely
    to be trained on, as in SB3's DQN buffer; an episode no longer than ``sequence_length`` is one chunk,
    trained whole from its start. A sequence never crosses an episode boundary. The recurrent state starts
    at zero ``burn_in`` steps before the chunk (or at the episode start, if closer); the burn-in steps
    only warm the state up and carry no loss (R2D2's burn-in).

    :param buffer_size: Capacity in transitions; ``buffer_size // max_episode_length`` episodes are kept.
    :param observation_space: A Box space (observations are stored flattened).
    :param action_space: A Discrete space.
    :param device: Torch device of the sampled tensors.
    :param n_envs: Number of parallel envs feeding ``add``.
    :param optimize_memory_usage: Not supported (episodes are stored once already); must be False.
    :param handle_timeout_termination: Treat ``TimeLimit.truncated`` episode ends as truncations that
        bootstrap, not as terminations (SB3's convention).
    :param max_episode_length: Longest episode, in steps (DRQN reads it from the env's ``TimeLimit``).
    :param sequence_length: Steps per trained chunk.
    :param burn_in: Steps unrolled before a chunk, without loss, to warm up the recurrent state.
    """

    observation_space: spaces.Box
    action_space: spaces.Discrete

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        *,
        max_episode_length: int,
        sequence_length: int = 25,
        burn_in: int = 0,
    ) -> None:
        check_drqn_spaces(observation_space, action_space)
        if optimize_memory_usage:
            raise ValueError("EpisodeSequenceBuffer does not support optimize_memory_usage=True; pass False")
        for name, value, least in (
            ("max_episode_length", max_episode_length, 1),
            ("sequence_length", sequence_length, 1),
            ("burn_in", burn_in, 0),
            ("n_envs", n_envs, 1),
        ):
            if int(value) != value or value < least:
                raise ValueError(f"EpisodeSequenceBuffer {name} must be an integer >= {least}, got {value!r}")
        if buffer_size < max_episode_length:
            raise ValueError(
                f"EpisodeSequenceBuffer buffer_size={buffer_size} must hold at least one episode of "
                f"max_episode_length={max_episode_length} steps"
            )
        super().__init__(buffer_size, observation_space, action_space, device, n_envs=n_envs)
        self.handle_timeout_termination = handle_timeout_termination
        self.max_episode_length = int(max_episode_length)
        self.sequence_length = int(sequence_length)
        self.burn_in = int(burn_in)
        self.obs_dim = int(np.prod(cast(spaces.Box, observation_space).shape))
        self.capacity = buffer_size // self.max_episode_length
        self.reset()

    def reset(self) -> None:
        """Forget every stored and every unfinished episode."""
        super().reset()
        # The state of a single-agent episode is its observation: stored once.
        self.storage = EpisodeStorage(
            self.capacity, self.max_episode_length, 1, self.obs_dim, self.obs_dim, state_from_obs=True
        )
        self._pending_obs = np.zeros((self.n_envs, self.max_episode_length + 1, self.obs_dim), dtype=np.float32)
        self._pending_actions = np.zeros((self.n_envs, self.max_episode_length), dtype=np.int64)
        self._pending_rewards = np.zeros((self.n_envs, self.max_episode_length), dtype=np.float32)
        self._pending_length = np.zeros(self.n_envs, dtype=np.int64)
        self._reset_prompted_flags()

    def _reset_prompted_flags(self) -> None:
        self._pending_prompted = np.zeros((self.n_envs, self.max_episode_length), dtype=bool)
        self._next_prompted: np.ndarray | None = None

    def mark_prompted(self, prompted: np.ndarray) -> None:
        """
        Flag the actions of the next :meth:`add` as the contextual predictor's (stored with the episode, as the
        multi-agent buffer's ``prompted``); without a call, that step's actions are the learner's.

        :param prompted: ``[n_envs]`` booleans.
        """
        self._next_prompted = np.asarray(prompted, dtype=bool).reshape(self.n_envs)

    @property
    def unfinished_lengths(self) -> np.ndarray:
        """Steps recorded so far of each env's unfinished episode (``[n_envs]``, not pickled: see ``__getstate__``)."""
        return self._pending_length

    @property
    def n_episodes(self) -> int:
        """Number of finished episodes stored."""
        return len(self.storage)

    def size(self) -> int:
        """Number of transitions in the stored (finished) episodes."""
        return int(self.storage.lengths[: len(self.storage)].sum())

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """
        Record one step of every env (SB3's ``ReplayBuffer.add`` signature); finished episodes are committed.

        :param obs: Observations ``[n_envs, *obs_shape]`` the actions were taken on.
        :param next_obs: Following observations (the terminal one where an episode ended).
        :param action: ``[n_envs]`` action indices.
        :param reward: ``[n_envs]``.
        :param done: ``[n_envs]`` episode ends (termination or truncation).
        :param infos: One info dict per env; ``TimeLimit.truncated`` marks a truncation.
        """
        rows = np.arange(self.n_envs)
        steps = self._pending_length
        self._pending_obs[rows, steps] = np.asarray(obs, dtype=np.float32).reshape(self.n_envs, self.obs_dim)
        self._pending_obs[rows, steps + 1] = np.asarray(next_obs, dtype=np.float32).reshape(self.n_envs, self.obs_dim)
        self._pending_actions[rows, steps] = np.asarray(action).reshape(self.n_envs)
        self._pending_rewards[rows, steps] = np.asarray(reward, dtype=np.float32).reshape(self.n_envs)
        self._pending_prompted[rows, steps] = False if self._next_prompted is None else self._next_prompted
        self._next_prompted = None
        self._pending_length += 1
        done = np.asarray(done, dtype=bool).reshape(self.n_envs)
        for env_idx in np.flatnonzero(done | (self._pending_length == self.max_episode_length)):
            truncated = self.handle_timeout_termination and infos[env_idx].get("TimeLimit.truncated", False)
            self._commit(int(env_idx), terminated=bool(done[env_idx]) and not truncated)

    def end_episodes(self) -> None:
        """Commit every unfinished episode as truncated (call before the envs are reset mid-episode)."""
        for env_idx in np.flatnonzero(self._pending_length > 0):
            self._commit(int(env_idx), terminated=False)

    def _commit(self, env_idx: int, terminated: bool) -> None:
        length = int(self._pending_length[env_idx])
        obs = self._pending_obs[env_idx, : length + 1]
        self.storage.add(
            Trajectory(
                obs=obs[:, None, :],
                state=obs,
                actions=self._pending_actions[env_idx, :length, None],
                rewards=self._pending_rewards[env_idx, :length],
                terminated=terminated,
                prompted=self._pending_prompted[env_idx, :length, None].copy(),
            )
        )
        self._pending_length[env_idx] = 0
        self.pos = self.storage.n_added % self.capacity
        self.full = self.storage.n_added >= self.capacity

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> SequenceBufferSamples:
        """
        Draw ``batch_size`` chunks uniformly (see the class docstring) as padded sequences.

        :param batch_size: Number of sequences.
        :param env: The ``VecNormalize`` wrapper, if any, to normalise observations and rewards.
        :return: Tensors ``[batch, time (+ 1), ...]`` with ``time = burn_in + sequence_length`` at most.
        """
        if self.n_episodes == 0:
            raise ValueError("EpisodeSequenceBuffer holds no finished episode yet; sample after one has ended")
        n_chunks = self._chunks_per_episode()
        return self._get_samples(np.random.randint(n_chunks.sum(), size=batch_size), env=env)

    def _chunks_per_episode(self) -> np.ndarray:
        return -(-self.storage.lengths[: self.n_episodes] // self.sequence_length)

    def _get_samples(  # type: ignore[override]  # sequences of an episode, not SB3's transitions
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> SequenceBufferSamples:
        """
        The sequences of the given chunks.

        :param batch_inds: Chunk indices, counting the chunks of stored episode 0 first, then episode 1, ...
        :param env: The ``VecNormalize`` wrapper, if any.
        """
        lengths = self.storage.lengths[: self.n_episodes]
        n_chunks = self._chunks_per_episode()
        last_chunk = np.cumsum(n_chunks)
        rows = np.searchsorted(last_chunk, batch_inds, side="right")
        chunk_start = (batch_inds - (last_chunk[rows] - n_chunks[rows])) * self.sequence_length
        chunk_length = np.minimum(self.sequence_length, lengths[rows] - chunk_start)
        burn = np.minimum(self.burn_in, chunk_start)
        first_step = chunk_start - burn
        horizon = int((burn + chunk_length).max())

        offsets = np.arange(horizon + 1)
        obs_steps = np.minimum(first_step[:, None] + offsets[None, :], self.max_episode_length)
        act_steps = np.minimum(obs_steps[:, :horizon], self.max_episode_length - 1)
        observations = self.storage.obs[rows[:, None], obs_steps, 0]
        actions = self.storage.actions[rows[:, None], act_steps, 0]
        rewards = self.storage.rewards[rows[:, None], act_steps]
        trained = (offsets[None, :horizon] >= burn[:, None]) & (
            offsets[None, :horizon] < (burn + chunk_length)[:, None]
        )
        final_step = act_steps == (lengths[rows] - 1)[:, None]
        dones = trained & final_step & self.storage.terminated[rows, None]
        if env is not None:
            flat = cast(np.ndarray, env.normalize_obs(observations.reshape(-1, *self.obs_shape)))
            observations = flat.reshape(observations.shape)
            rewards = env.normalize_reward(rewards).astype(np.float32)
        return SequenceBufferSamples(
            observations=self.to_torch(observations.astype(np.float32, copy=False), copy=False),
            actions=self.to_torch(actions, copy=False),
            rewards=self.to_torch(rewards, copy=False),
            dones=self.to_torch(dones.astype(np.float32), copy=False),
            mask=self.to_torch(trained.astype(np.float32), copy=False),
        )

    def __getstate__(self) -> dict[str, Any]:
        # Unfinished episodes are not saved: after loading, the envs restart and would extend them wrongly.
        state = self.__dict__.copy()
        state["_pending_length"] = np.zeros_like(self._pending_length)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if "_pending_prompted" not in state:  # pickled before the buffer kept the predictor's steps
            self._reset_prompted_flags()
