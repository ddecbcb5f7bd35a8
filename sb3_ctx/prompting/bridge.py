"""
The replay-buffer-to-tree bridge: turns what an episode buffer holds into :class:`Trajectory` objects.

Its input contract is :class:`EpisodeSource`, a handful of padded numpy arrays, so that the DRQN
sequence buffer and the multi-agent episode buffer (both built on
:class:`sb3_ctx.common.episode_storage.EpisodeStorage`) feed the tree and the pool the same way.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from sklearn.cluster import KMeans

from sb3_ctx.prompting.config import ROUTE_RANKINGS
from sb3_ctx.prompting.trajectory import Trajectory


class EpisodeSource(Protocol):
    """
    What the bridge reads: rows ``0 .. len(source) - 1`` are stored episodes, padded in time.

    ``obs[N, T + 1, n_agents, obs_dim]``, ``state[N, T + 1, state_dim]``, ``actions[N, T, n_agents]``,
    ``rewards[N, T]``, ``terminated[N]`` and ``lengths[N]`` (real transitions per row).
    """

    @property
    def obs(self) -> np.ndarray: ...

    @property
    def state(self) -> np.ndarray: ...

    @property
    def actions(self) -> np.ndarray: ...

    @property
    def rewards(self) -> np.ndarray: ...

    @property
    def terminated(self) -> np.ndarray: ...

    @property
    def lengths(self) -> np.ndarray: ...

    def __len__(self) -> int: ...


@dataclass(frozen=True)
class JoinedEpisodes:
    """The stored episodes of several buffers of one shape, one after the other (copies of their arrays)."""

    obs: np.ndarray
    state: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    lengths: np.ndarray

    def __len__(self) -> int:
        return len(self.lengths)


def joined_episodes(sources: Sequence[EpisodeSource]) -> EpisodeSource:
    """
    :param sources: Episode buffers padded to the same length (the learner's own and, with
        ``prompt_data="separate"``, the prompted episodes' buffer).
    :return: The one source itself, or the stored episodes of all of them as one source, in order.
    """
    if len(sources) == 1:
        return sources[0]
    names = ("obs", "state", "actions", "rewards", "terminated", "lengths")
    arrays = {name: np.concatenate([getattr(s, name)[: len(s)] for s in sources]) for name in names}
    return JoinedEpisodes(**arrays)


def trajectories_at(source: EpisodeSource, rows: np.ndarray | list[int]) -> list[Trajectory]:
    """
    The episodes stored in the given rows.

    :param source: An episode buffer.
    :param rows: Row indices, each ``< len(source)``.
    """
    size = len(source)
    out = []
    for row in np.asarray(rows, dtype=np.int64):
        if not 0 <= row < size:
            raise IndexError(f"Row {row} holds no episode (the buffer has {size})")
        steps = int(source.lengths[row])
        out.append(
            Trajectory(
                obs=source.obs[row, : steps + 1],
                state=source.state[row, : steps + 1],
                actions=source.actions[row, :steps],
                rewards=source.rewards[row, :steps],
                terminated=bool(source.terminated[row]),
            )
        )
    return out


def discounted_returns(source: EpisodeSource, gamma: float) -> np.ndarray:
    """Discounted return of every stored episode, ``[len(source)]`` (padding rewards are zero)."""
    size = len(source)
    rewards = source.rewards[:size].astype(np.float64)
    steps = np.arange(rewards.shape[1])
    mask = steps[None, :] < source.lengths[:size, None]
    return (rewards * mask * gamma ** steps[None, :]).sum(axis=1)


def start_advantages(source: EpisodeSource, gamma: float, n_clusters: int, seed: int | None = None) -> np.ndarray:
    """
    Every stored episode's discounted return minus the mean return of the episodes whose start state falls
    in the same k-means cluster (ours: an episode is good for where it started, not for a lucky start).

    :param source: An episode buffer.
    :param gamma: Discount of the returns.
    :param n_clusters: At most this many clusters of the start states (fewer with fewer distinct starts).
    :param seed: Seed of k-means.
    :return: ``[len(source)]`` advantages.
    """
    returns = discounted_returns(source, gamma)
    starts = source.state[: len(returns), 0].astype(np.float64)
    k = min(n_clusters, len(np.unique(starts, axis=0)))
    if k < 2:
        return returns - returns.mean() if len(returns) else returns
    labels = KMeans(n_clusters=k, n_init=1, random_state=seed).fit_predict(starts)
    cluster_mean = np.bincount(labels, weights=returns, minlength=k) / np.bincount(labels, minlength=k)
    return returns - cluster_mean[labels]


def top_trajectories(
    source: EpisodeSource,
    k: int,
    gamma: float,
    ranking: str = "return",
    n_clusters: int = 16,
    seed: int | None = None,
) -> list[Trajectory]:
    """
    The ``k`` best stored episodes, best first.

    :param source: An episode buffer.
    :param k: How many to take (fewer if the buffer holds fewer).
    :param gamma: Discount of the ranking return.
    :param ranking: ``"return"`` (highest discounted return, the paper's) or ``"advantage"``
        (:func:`start_advantages`, ours).
    :param n_clusters: Start-state clusters of the ``"advantage"`` ranking.
    :param seed: Seed of its k-means.
    """
    if ranking not in ROUTE_RANKINGS:
        raise ValueError(f"top_trajectories ranking must be one of {list(ROUTE_RANKINGS)}, got {ranking!r}")
    if ranking == "advantage":
        scores = start_advantages(source, gamma, n_clusters, seed)
    else:
        scores = discounted_returns(source, gamma)
    return trajectories_at(source, best_rows(scores, k))


def best_rows(scores: np.ndarray, k: int) -> np.ndarray:
    """:return: The rows of the ``k`` highest ``scores`` (all of them if fewer), highest first."""
    k = min(k, len(scores))
    if k == 0:
        return np.empty(0, dtype=np.int64)
    best = np.argpartition(-scores, k - 1)[:k]
    return best[np.argsort(-scores[best], kind="stable")]


def random_trajectories(source: EpisodeSource, k: int, rng: np.random.Generator) -> list[Trajectory]:
    """Up to ``k`` distinct stored episodes, uniformly at random."""
    size = len(source)
    rows = rng.choice(size, size=min(k, size), replace=False) if size else np.empty(0, dtype=np.int64)
    return trajectories_at(source, rows)
