"""The trajectory pool (paper section 5.3.2): the tree's contract, with routes taken straight from the best episodes."""

from __future__ import annotations

import heapq
from collections.abc import Sequence

import numpy as np

from sb3_ctx.prompting.config import PromptConfig
from sb3_ctx.prompting.trajectory import Route, Trajectory
from sb3_ctx.prompting.tree import (
    DIRICHLET_ALPHA,
    InsertResult,
    check_layout,
    check_route_count,
    resolve_noise,
    trajectory_layout,
)


class TrajectoryPool:
    """
    The ``config.build_trajectories`` best episodes by discounted return (``config.gamma``), as routes.

    A drop-in for :class:`~sb3_ctx.prompting.tree.TrajectoryTree`: ``build``, ``insert``, ``select_routes``,
    ``prune`` (a no-op), ``n_nodes`` (trajectories kept), ``depth`` (longest kept route + 1) and ``stats``.
    Routes are whole trajectories cut to ``config.max_depth`` transitions, like the tree's depth cap.

    :param config: Hyperparameters; ``PromptConfig()`` when omitted.
    :param seed: Seed of the route noise.
    """

    def __init__(self, config: PromptConfig | None = None, seed: int | None = None):
        if config is not None and not isinstance(config, PromptConfig):
            raise TypeError(f"TrajectoryPool config must be a PromptConfig, got {type(config).__name__}")
        self.config = config if config is not None else PromptConfig()
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._layout: tuple[int, int, int] | None = None
        # Min-heap of (return, arrival number, trajectory): the worst kept one is on top; arrival breaks ties.
        self._heap: list[tuple[float, int, Trajectory]] = []
        self._arrivals = 0

    @property
    def is_built(self) -> bool:
        """Whether :meth:`build` has run."""
        return self._layout is not None

    @property
    def n_nodes(self) -> int:
        """Number of trajectories kept."""
        return len(self._heap)

    @property
    def depth(self) -> int:
        """Longest kept route length + 1; 0 when empty."""
        if not self._heap:
            return 0
        return min(max(traj.length for _, _, traj in self._heap), self.config.max_depth) + 1

    def build(
        self, trajectories: Sequence[Trajectory], cluster_trajectories: Sequence[Trajectory] | None = None
    ) -> None:
        """
        Empty the pool and keep the ``config.build_trajectories`` best of ``trajectories``.

        :param trajectories: Candidate episodes; all must share one layout.
        :param cluster_trajectories: Ignored (the pool does not cluster); accepted for the tree's contract.
        """
        trajectories = list(trajectories)
        layout = trajectory_layout(trajectories)
        self._layout = layout
        self._heap = []
        self._arrivals = 0
        for traj in trajectories:
            self._offer(traj)

    def insert(self, trajectory: Trajectory) -> InsertResult:
        """
        Keep an episode if the pool has room or it beats the worst one kept (which then goes).

        :param trajectory: The episode; it must have the layout the pool was built with.
        :return: ``expanded=True`` (at depth 0) when it was kept.
        """
        check_layout(trajectory, self._check_built("insert"))
        kept = self._offer(trajectory)
        return InsertResult(expanded=kept, expanded_depth=0 if kept else None, matched_depth=0, n_nodes=self.n_nodes)

    def select_routes(self, k: int, noise: str | None = None, rng: np.random.Generator | None = None) -> list[Route]:
        """
        ``k`` routes: the top ``k`` trajectories by return, or with noise a random sample weighted toward the top.

        With noise, trajectories are drawn without replacement, weighted toward the top. With ``s =
        route_noise_scale`` and ``z`` the standardised returns, ``"gumbel"`` ranks them by ``z + Gumbel(0, s)``
        (a draw from ``softmax(z / s)``) and ``"dirichlet"`` draws them with probabilities
        ``(1 - s)·softmax(z / s) + s·Dirichlet(0.3)``, the tree's mix. When ``k`` exceeds the pool, the order is
        repeated, so ``len == k``.

        :param k: Number of routes, ``>= 1``.
        :param noise: ``"none"``, ``"gumbel"`` or ``"dirichlet"``; ``config.route_noise`` when ``None``.
        :param rng: Generator of the noise; the pool's own seeded generator when omitted.
        :return: ``k`` routes.
        """
        check_route_count(k)
        noise = resolve_noise(noise, self.config)
        self._check_built("select_routes")
        rng = self._rng if rng is None else rng
        # Best first; the earlier arrival first among equal returns.
        ranked = sorted(self._heap, key=lambda item: (-item[0], item[1]))
        returns = np.array([item[0] for item in ranked])
        z = (returns - returns.mean()) / (returns.std() + 1e-8)
        scale = self.config.route_noise_scale
        if noise == "gumbel":
            order = np.argsort(-(z + rng.gumbel(0.0, scale, size=len(z))), kind="stable")
        elif noise == "dirichlet":
            softmax = np.exp((z - z.max()) / max(scale, 1e-8))
            probs = (1.0 - scale) * softmax / softmax.sum() + scale * rng.dirichlet(np.full(len(z), DIRICHLET_ALPHA))
            with np.errstate(divide="ignore"):
                # Gumbel-top-k: a draw without replacement from probs, zero-probability entries last.
                keys = np.log(probs) + rng.gumbel(size=len(z))
            order = np.argsort(-keys, kind="stable")
        else:
            order = np.arange(len(z))
        routes = [self._route(ranked[i][2]) for i in order[: min(int(k), len(order))]]
        return [routes[i % len(routes)] for i in range(int(k))]

    def prune(self) -> int:
        """Nothing to prune in a pool: returns 0."""
        self._check_built("prune")
        return 0

    def trajectories(self) -> list[Trajectory]:
        """The kept trajectories, best first."""
        return [item[2] for item in sorted(self._heap, key=lambda item: (-item[0], item[1]))]

    def stats(self) -> dict[str, float]:
        """Figures for logging, under the tree's names: ``tree_nodes``, ``tree_depth``, plus the kept returns' range."""
        returns = [item[0] for item in self._heap]
        return {
            "tree_nodes": float(self.n_nodes),
            "tree_depth": float(self.depth),
            "pool_best_return": float(max(returns, default=0.0)),
            "pool_worst_return": float(min(returns, default=0.0)),
        }

    def _offer(self, trajectory: Trajectory) -> bool:
        """Keep the trajectory if there is room or it strictly beats the worst kept one."""
        item = (float(trajectory.returns(self.config.gamma)[0]), self._arrivals, trajectory)
        self._arrivals += 1
        if len(self._heap) < self.config.build_trajectories:
            heapq.heappush(self._heap, item)
            return True
        if item[0] > self._heap[0][0]:
            heapq.heapreplace(self._heap, item)
            return True
        return False

    def _route(self, trajectory: Trajectory) -> Route:
        steps = min(trajectory.length, self.config.max_depth)
        if steps == trajectory.length:
            return Route.from_trajectory(trajectory)
        return Route(
            obs=trajectory.obs[:steps],
            actions=trajectory.actions[:steps],
            next_obs=trajectory.obs[1 : steps + 1],
            rewards=trajectory.rewards[:steps],
        )

    def _check_built(self, what: str) -> tuple[int, int, int]:
        """:return: The built ``(n_agents, obs_dim, state_dim)``; an unbuilt pool raises, naming ``what`` needed it."""
        if self._layout is None:
            raise RuntimeError(f"TrajectoryPool.{what} needs a built pool: call build(trajectories) first")
        return self._layout
