"""Per-depth k-means clustering of global states: the node identities and expansion thresholds of MCT²."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch as th
from sklearn.cluster import KMeans

from sb3_ctx.prompting.trajectory import Trajectory

# Lloyd iterations per depth; the paper fixes its EM loop at 100 iterations.
_KMEANS_MAX_ITER = 100
# k-means++ seeds are drawn from a random subsample of this many points per cluster (as MiniBatchKMeans' init_size).
_SEED_SAMPLE_PER_CLUSTER = 8
# Columns compared first when counting distinct states: distinct on them implies distinct states.
_FINGERPRINT_COLUMNS = 64


class DepthClustering:
    """
    One k-means model per depth (time step) over the global states ``state[t]`` of a batch of trajectories.

    At depth ``t`` the states of every trajectory that reaches ``t`` are clustered into
    ``min(n_clusters, distinct states)`` clusters; with no more distinct states than clusters, each
    distinct state is its own centroid (no k-means run). The *radius* of a depth is the RMS distance of
    its points to their centroid, and the expansion threshold is ``radius_scale * radius``.

    Where the radius is undefined or zero:

    - every point sits on its centroid (no more distinct states than clusters): the radius falls back to
      half the smallest distance between two centroids, so a state is matched when it is closer to a
      centroid than half-way to its nearest neighbour;
    - a single distinct state: the radius is ``0`` (only the same state matches);
    - a depth no clustering trajectory reached (deeper than the longest one): :meth:`assign` returns
      ``-1`` and :meth:`threshold` reuses the deepest fitted depth's threshold.

    :param n_clusters: At most this many clusters per depth.
    :param seed: Seed of the k-means initialisations (one per depth, derived from it); ``None`` for a fresh one.
    :param radius_scale: Multiplier of the radius in :meth:`threshold` (``PromptConfig.expand_radius_scale``).
    """

    def __init__(self, n_clusters: int, seed: int | None = None, radius_scale: float = 1.0):
        if isinstance(n_clusters, bool) or not isinstance(n_clusters, int) or n_clusters < 1:
            raise ValueError(f"DepthClustering.n_clusters must be an integer >= 1, got {n_clusters!r}")
        if not np.isfinite(radius_scale) or radius_scale <= 0:
            raise ValueError(f"DepthClustering.radius_scale must be a finite number > 0, got {radius_scale!r}")
        self.n_clusters = n_clusters
        self.seed = seed
        self.radius_scale = float(radius_scale)
        self._centroids: list[np.ndarray] = []
        self._centroid_sq_norms: list[np.ndarray] = []
        self._radii: list[float] = []
        self.state_dim: int | None = None

    @property
    def is_fitted(self) -> bool:
        """Whether :meth:`fit` has run."""
        return self.state_dim is not None

    @property
    def n_depths(self) -> int:
        """Number of fitted depths ``0 .. n_depths - 1``."""
        return len(self._centroids)

    def fit(self, trajectories: Sequence[Trajectory], max_depth: int) -> None:
        """
        Cluster the states of every depth ``0 .. max_depth`` (replacing any earlier fit).

        :param trajectories: The clustering sample; all must share one ``state_dim``.
        :param max_depth: Deepest depth to cluster (a tree of ``max_depth`` transitions has states at
            depths ``0 .. max_depth``).
        """
        if len(trajectories) == 0:
            raise ValueError("DepthClustering.fit needs at least one trajectory, got none")
        if isinstance(max_depth, bool) or not isinstance(max_depth, int) or max_depth < 0:
            raise ValueError(f"DepthClustering.fit: max_depth must be an integer >= 0, got {max_depth!r}")
        state_dims = {traj.state_dim for traj in trajectories}
        if len(state_dims) != 1:
            raise ValueError(
                f"DepthClustering.fit: all trajectories must share one state_dim, got {sorted(state_dims)}"
            )
        seeds = np.random.default_rng(self.seed).integers(0, 2**31 - 1, size=max_depth + 1)
        centroids, sq_norms, radii = [], [], []
        for depth in range(max_depth + 1):
            points = [traj.state[depth] for traj in trajectories if traj.length >= depth]
            if not points:
                break
            centers, radius = self._fit_depth(np.stack(points), int(seeds[depth]))
            centroids.append(centers.astype(np.float32))
            sq_norms.append(np.einsum("kd,kd->k", centers, centers).astype(np.float32))
            radii.append(radius)
        self._centroids, self._centroid_sq_norms, self._radii = centroids, sq_norms, radii
        self.state_dim = state_dims.pop()

    def assign(self, depth: int, state: np.ndarray) -> int:
        """
        Label of the nearest centroid at a depth (Eq. 7).

        :param depth: Time step ``>= 0``.
        :param state: One global state ``[state_dim]``.
        :return: The cluster label, or ``-1`` for a depth that was never fitted.
        """
        return int(self.assign_many(depth, np.asarray(state)[None])[0])

    def assign_many(self, depth: int, states: np.ndarray) -> np.ndarray:
        """
        Labels of the nearest centroids for a batch of states at one depth, in one vectorised call.

        :param depth: Time step ``>= 0``.
        :param states: Global states ``[n, state_dim]``.
        :return: ``[n]`` labels, all ``-1`` for a depth that was never fitted.
        """
        states = self._check(depth, states)
        if depth >= self.n_depths:
            return np.full(len(states), -1, dtype=np.int64)
        states = states.astype(np.float32, copy=False)
        # ||s - c||^2 = ||s||^2 - 2 s.c + ||c||^2: one float32 product for the batch (only the argmin matters).
        cross = states @ self._centroids[depth].T
        sq = np.einsum("nd,nd->n", states, states)[:, None] - 2.0 * cross + self._centroid_sq_norms[depth]
        return np.argmin(sq, axis=1).astype(np.int64)

    def threshold(self, depth: int) -> float:
        """
        Distance above which a state at this depth starts a new node: ``radius_scale * radius``.

        :param depth: Time step ``>= 0``; depths beyond the fitted ones reuse the deepest fitted threshold.
        """
        self._check_fitted()
        self._check_depth(depth)
        return self.radius_scale * self._radii[min(depth, self.n_depths - 1)]

    def centroids(self, depth: int) -> np.ndarray:
        """The ``[k, state_dim]`` float32 centroids of a fitted depth (a copy)."""
        self._check_fitted()
        self._check_depth(depth)
        if depth >= self.n_depths:
            raise ValueError(f"Depth {depth} was never fitted; fitted depths are 0 .. {self.n_depths - 1}")
        return self._centroids[depth].copy()

    def _fit_depth(self, points: np.ndarray, seed: int) -> tuple[np.ndarray, float]:
        """Centroids ``[k, state_dim]`` and radius of one depth's points."""
        rng = np.random.default_rng(seed)
        distinct = self._distinct_rows(points, rng)
        if distinct is not None:
            return distinct, _half_closest_gap(distinct)
        kmeans = KMeans(
            n_clusters=self.n_clusters,
            init=_kmeans_plusplus_seeds(points, self.n_clusters, rng),
            n_init=1,
            max_iter=_KMEANS_MAX_ITER,
            tol=0.0,  # stop when the labels stop changing; a relative tol costs a variance pass over wide states
            random_state=seed,
        )
        kmeans.fit(points)
        # inertia_ is the sum of squared distances to the closest centroid: radius = RMS distance.
        return kmeans.cluster_centers_.astype(np.float64), float(np.sqrt(kmeans.inertia_ / len(points)))

    def _distinct_rows(self, points: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
        """The distinct rows (float64, first-seen order) when there are at most ``n_clusters``, else ``None``."""
        if points.shape[1] > _FINGERPRINT_COLUMNS:
            columns = np.sort(rng.choice(points.shape[1], size=_FINGERPRINT_COLUMNS, replace=False))
            # Rows that differ on a few columns are distinct: rule out the common case cheaply.
            if len({row.tobytes() for row in points[:, columns]}) > self.n_clusters:
                return None
        first_seen = dict.fromkeys(row.tobytes() for row in points)
        if len(first_seen) > self.n_clusters:
            return None
        return np.stack([np.frombuffer(key, dtype=points.dtype) for key in first_seen]).astype(np.float64)

    def _check(self, depth: int, states: np.ndarray) -> np.ndarray:
        self._check_fitted()
        self._check_depth(depth)
        states = np.asarray(states)
        if states.ndim != 2 or states.shape[1] != self.state_dim:
            raise ValueError(f"States must have shape [n, state_dim={self.state_dim}], got {states.shape}")
        return states

    def _check_fitted(self) -> None:
        if not self.is_fitted:
            raise RuntimeError("DepthClustering is not fitted yet: call fit(trajectories, max_depth) first")

    @staticmethod
    def _check_depth(depth: int) -> None:
        if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)) or depth < 0:
            raise ValueError(f"Depth must be an integer >= 0, got {depth!r}")


def _half_closest_gap(centers: np.ndarray) -> float:
    """Half the smallest distance between two centroids (0 for a single one): the radius of exact centroids."""
    if len(centers) < 2:
        return 0.0
    norms = np.einsum("kd,kd->k", centers, centers)
    sq = np.maximum(norms[:, None] + norms[None, :] - 2.0 * centers @ centers.T, 0.0)
    return 0.5 * float(np.sqrt(sq[np.triu_indices(len(centers), k=1)].min()))


def _kmeans_plusplus_seeds(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """
    k-means++ seeding (D² sampling) on a random subsample of ``_SEED_SAMPLE_PER_CLUSTER * k`` points.

    The subsample's Gram matrix gives all its squared distances in one product, where seeding on every
    point costs one pass over the wide states per centre; the Lloyd iterations that follow use every point.
    """
    size = min(len(points), _SEED_SAMPLE_PER_CLUSTER * k)
    sample = points[np.sort(rng.choice(len(points), size=size, replace=False))]
    # torch's matmul: numpy's BLAS here is ~10x slower on these wide (up to 15000-dim) states.
    wide = th.from_numpy(np.ascontiguousarray(sample, dtype=np.float32))
    gram = (wide @ wide.T).double().numpy()
    sq = np.maximum(np.diag(gram)[:, None] + np.diag(gram)[None, :] - 2.0 * gram, 0.0)
    chosen = [int(rng.integers(size))]
    sq_gaps = sq[chosen[0]].copy()
    while len(chosen) < k:
        total = sq_gaps.sum()
        # Rounding can leave no mass when the points barely differ: then any point not chosen yet will do.
        weights = sq_gaps if total > 0 else np.isin(np.arange(size), chosen, invert=True).astype(np.float64)
        chosen.append(int(rng.choice(size, p=weights / weights.sum())))
        sq_gaps = np.minimum(sq_gaps, sq[chosen[-1]])
    return sample[chosen]
