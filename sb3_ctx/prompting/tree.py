"""
The Monte-Carlo Trajectory Tree (MCT², paper section 4.2.1): clustered states as nodes, joint actions as edges.

Nodes are indexed by id (id ``0`` is the hidden root at depth ``-1``): scalars in flat arrays, wide rows in
lists (so growing the tree never copies them). Each node keeps its visit count ``Γ``, value ``Q``, the running
means of the global states (its centroid) and of the per-agent observations that fell into it, the joint action
of the edge into it and the running mean ``r_{p→c}`` of the rewards seen on that edge. Its outgoing edges map a
joint action to the children under it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sb3_ctx.prompting.clustering import DepthClustering
from sb3_ctx.prompting.config import ROUTE_NOISES, PromptConfig
from sb3_ctx.prompting.trajectory import Route, Trajectory

_ROOT = 0
# The root's single edge into depth 0: the starting state is not chosen by an action.
_START_EDGE = b""
# float32 running means drift by ~1e-7 relative, so an identical state must match within this relative slack.
_MATCH_RTOL = 1e-5
# Concentration of the Dirichlet route noise (AlphaZero's chess value; a node has at most sample_width children).
DIRICHLET_ALPHA = 0.3
# Fraction of max_nodes evicted at once when the cap is hit, so the leaf scan is amortised over many insertions.
_EVICT_FRACTION = 1 / 32


@dataclass(frozen=True)
class InsertResult:
    """
    What one insertion did to a tree or pool.

    :param expanded: A node was created by this insertion (for the pool: the trajectory was kept).
    :param expanded_depth: Depth of the new node (``0`` = first real state), ``None`` when nothing was expanded.
    :param matched_depth: Transitions walked along existing nodes before stopping (the matched route length).
    :param n_nodes: Node count after the insertion and any ``max_nodes`` eviction.
    """

    expanded: bool
    expanded_depth: int | None
    matched_depth: int
    n_nodes: int


@dataclass(frozen=True)
class NodeSnapshot:
    """
    A read-only copy of one node, for inspection and tests.

    :param node_id: Storage index of the node (ids of removed nodes are reused).
    :param depth: Time step of the node (``0`` = first real state).
    :param visits: Visit count ``Γ``.
    :param value: Value ``Q`` (Eq. 8).
    :param reward: Running mean ``r_{p→c}`` of the rewards on the edge into the node (``0`` at depth 0).
    :param action: Joint action of the edge into the node, ``None`` at depth 0.
    :param centroid: Running mean of the global states that fell into the node.
    :param obs_mean: Running mean of the per-agent observations ``[n_agents, obs_dim]``.
    :param n_edges: Number of distinct outgoing joint actions.
    :param n_children: Number of children over all edges.
    :param best_return: The best discounted return-to-go of the episodes that passed through the node (from its
        step on); ``-inf`` before any.
    """

    node_id: int
    depth: int
    visits: int
    value: float
    reward: float
    action: np.ndarray | None
    centroid: np.ndarray
    obs_mean: np.ndarray
    n_edges: int
    n_children: int
    best_return: float = -np.inf


def sampled_pucb(
    action_values: np.ndarray,
    child_visits: np.ndarray,
    parent_visits: float,
    c_ucb: float,
    prior: np.ndarray | None = None,
) -> np.ndarray:
    """
    Sampled PUCB scores of a node's children (Eq. 9), as written, with ``log(max(Γ_child, 1))``.

    :param action_values: ``Q(c, a)`` of each child.
    :param child_visits: ``Γ_child`` of each child.
    :param parent_visits: ``Γ_parent``.
    :param c_ucb: Exploration weight.
    :param prior: ``π(a)``; the empirical visit share ``Γ_child / Γ_parent`` when omitted.
    :return: One score per child.
    """
    child = np.asarray(child_visits, dtype=np.float64)
    if prior is None:
        prior = child / max(float(parent_visits), 1.0)
    exploration = np.sqrt(np.log(np.maximum(child, 1.0)) / (1.0 + parent_visits))
    return np.asarray(action_values, dtype=np.float64) + c_ucb * np.asarray(prior) * exploration


def trajectory_layout(trajectories: Sequence[Trajectory], what: str = "trajectories") -> tuple[int, int, int]:
    """
    The shared ``(n_agents, obs_dim, state_dim)`` of a non-empty batch of trajectories.

    :param trajectories: The batch.
    :param what: How the batch is named in error messages.
    """
    if len(trajectories) == 0:
        raise ValueError(f"{what} must hold at least one Trajectory, got none")
    for traj in trajectories:
        if not isinstance(traj, Trajectory):
            raise TypeError(f"{what} must hold Trajectory objects, got {type(traj).__name__}")
    layouts = {(t.n_agents, t.obs_dim, t.state_dim) for t in trajectories}
    if len(layouts) != 1:
        raise ValueError(f"All {what} must share (n_agents, obs_dim, state_dim), got {sorted(layouts)}")
    return layouts.pop()


def check_layout(trajectory: Trajectory, expected: tuple[int, int, int]) -> None:
    """
    Reject a trajectory whose ``(n_agents, obs_dim, state_dim)`` differs from what a tree or pool was built with.

    :param trajectory: The trajectory to check.
    :param expected: The built ``(n_agents, obs_dim, state_dim)``.
    """
    if not isinstance(trajectory, Trajectory):
        raise TypeError(f"Expected a Trajectory, got {type(trajectory).__name__}")
    got = (trajectory.n_agents, trajectory.obs_dim, trajectory.state_dim)
    for i in (2, 0, 1):  # state_dim first: it is what the tree matches on
        name, want, have = ("n_agents", "obs_dim", "state_dim")[i], expected[i], got[i]
        if want != have:
            raise ValueError(f"Trajectory {name}={have} does not match the {name}={want} it was built with")


def resolve_noise(noise: str | None, config: PromptConfig) -> str:
    """The route noise to use: ``config.route_noise`` when ``noise`` is ``None``, validated."""
    noise = config.route_noise if noise is None else noise
    if noise not in ROUTE_NOISES:
        raise ValueError(f"Route noise must be one of {list(ROUTE_NOISES)} or None, got {noise!r}")
    return noise


def check_route_count(k: int) -> None:
    """Reject a route count that is not an integer ``>= 1``."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"The number of routes k must be an integer >= 1, got {k!r}")


class TrajectoryTree:
    """
    MCT²: built from the best trajectories of a replay buffer, grown by one node per new episode
    (Algorithm 2), valued by back-propagation (Eq. 8) and read by greedy sampled PUCB (Eq. 9).

    Matching uses the global states ``trajectory.state[t]``; routes are built from the nodes' running
    means of the per-agent observations. The hidden root (depth ``-1``) is the parent of the depth-0
    nodes under one dummy edge. The tree holds at most ``config.max_nodes`` nodes (root excluded) and
    nodes at depths ``0 .. config.max_depth``.

    :param config: Hyperparameters; ``PromptConfig()`` when omitted.
    :param seed: Seed of the clustering, of the clustering subsample and of the route noise.
    """

    def __init__(self, config: PromptConfig | None = None, seed: int | None = None):
        if config is not None and not isinstance(config, PromptConfig):
            raise TypeError(f"TrajectoryTree config must be a PromptConfig, got {type(config).__name__}")
        self.config = config if config is not None else PromptConfig()
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._clustering: DepthClustering | None = None
        self._layout: tuple[int, int, int] | None = None

    # ------------------------------------------------------------------ public API

    @property
    def is_built(self) -> bool:
        """Whether :meth:`build` has run."""
        return self._layout is not None

    @property
    def n_nodes(self) -> int:
        """Number of nodes, the hidden root excluded."""
        return self._n_alive if self.is_built else 0

    @property
    def depth(self) -> int:
        """Deepest node's depth + 1 (the longest route length + 1); 0 when empty."""
        if not self.is_built:
            return 0
        filled = np.flatnonzero(self._depth_counts)
        return int(filled[-1]) + 1 if len(filled) else 0

    @property
    def clustering(self) -> DepthClustering | None:
        """The per-depth clustering of the last build (``None`` before)."""
        return self._clustering

    def build(
        self, trajectories: Sequence[Trajectory], cluster_trajectories: Sequence[Trajectory] | None = None
    ) -> None:
        """
        Destroy the tree and build it anew (paper Fig. 3, left).

        The clustering is fitted on (at most ``config.cluster_trajectories`` of) ``cluster_trajectories``,
        then each trajectory is laid in as a whole path from the root, best discounted return first so
        that the best joint actions claim a node's ``sample_width`` edge slots. Under an edge, the child
        with the cluster label of the next state is reused, else a new node is created; a full node (no
        free edge slot) ends the path. Values come from the same back-propagation as :meth:`insert`.

        :param trajectories: The trajectories to lay in (the top ones of the buffer, by return).
        :param cluster_trajectories: The clustering sample (a random batch of the buffer); defaults to ``trajectories``.
        """
        trajectories = list(trajectories)
        layout = trajectory_layout(trajectories)
        clusters = trajectories if cluster_trajectories is None else list(cluster_trajectories)
        cluster_layout = trajectory_layout(clusters, "cluster_trajectories")
        if cluster_layout[2] != layout[2]:
            raise ValueError(
                f"cluster_trajectories have state_dim={cluster_layout[2]} but trajectories have state_dim={layout[2]}"
            )
        cfg = self.config
        if len(clusters) > cfg.cluster_trajectories:
            picked = np.sort(self._rng.choice(len(clusters), size=cfg.cluster_trajectories, replace=False))
            clusters = [clusters[i] for i in picked]
        clustering = DepthClustering(cfg.n_clusters, seed=self.seed, radius_scale=cfg.expand_radius_scale)
        clustering.fit(clusters, cfg.max_depth)

        labels = np.full((len(trajectories), cfg.max_depth + 1), -1, dtype=np.int64)
        lengths = np.array([traj.length for traj in trajectories])
        for depth in range(min(cfg.max_depth, int(lengths.max())) + 1):
            rows = np.flatnonzero(lengths >= depth)
            states = np.stack([trajectories[i].state[depth] for i in rows])
            labels[rows, depth] = clustering.assign_many(depth, states)

        self._clustering = clustering
        self._allocate(layout)
        # Best first; the stable sort keeps the given order among equal returns.
        order = np.argsort(-np.array([traj.returns(cfg.gamma)[0] for traj in trajectories]), kind="stable")
        for i in order:
            self._lay(trajectories[i], labels[i])

    def insert(self, trajectory: Trajectory) -> InsertResult:
        """
        Add one finished episode (Algorithm 2), expanding at most one node, then back-propagate (Eq. 8).

        Walk from the root: with no edge for ``a_t`` at the current node, expand one node for ``s_{t+1}``
        under a new edge (only if the node has fewer than ``sample_width`` edges) and stop; otherwise go to
        the child under ``a_t`` nearest to ``s_{t+1}``, or expand a new node there and stop when that
        distance is above the depth's threshold. A walk that reaches the end (or ``max_depth``) adds no node.

        :param trajectory: The episode; it must have the layout the tree was built with.
        :return: What the insertion did.
        """
        check_layout(trajectory, self._check_built("insert"))
        return self._lay(trajectory, labels=None)

    def select_routes(self, k: int, noise: str | None = None, rng: np.random.Generator | None = None) -> list[Route]:
        """
        ``k`` routes from the root to a leaf by greedy sampled PUCB (Eq. 9).

        At every node, step to the child with the highest score. ``Q(c, a)`` of Eq. 9 is read as the value of
        stepping into the child, ``r_{p→c} + gamma·Q_c`` (a node's own ``Q`` excludes the reward of the edge into
        it, which would hide a last-step reward); under the root's dummy edge it is ``Q_c``, and only
        depth-0 nodes with a child are eligible, so that every route has at least one transition.
        Without noise the ``k`` routes are identical (the same route ``k`` times, so ``len == k`` always);
        ``"gumbel"`` adds ``Gumbel(0, route_noise_scale)`` to the scores and ``"dirichlet"`` mixes ``π`` with
        ``Dirichlet(0.3)`` noise of weight ``route_noise_scale``, drawn afresh at every step of every route.

        :param k: Number of routes, ``>= 1``.
        :param noise: ``"none"``, ``"gumbel"`` or ``"dirichlet"``; ``config.route_noise`` when ``None``.
        :param rng: Generator of the noise; the tree's own seeded generator when omitted.
        :return: ``k`` routes.
        """
        check_route_count(k)
        noise = resolve_noise(noise, self.config)
        self._check_built("select_routes")
        rng = self._rng if rng is None else rng
        if noise == "none":
            return [self._descend(noise, rng)] * int(k)
        return [self._descend(noise, rng) for _ in range(int(k))]

    def prune(self) -> int:
        """
        Keep at most ``prune_width`` children per node at depths ``< prune_depth``, dropping the least
        visited first (the hidden root's children, the starting clusters, are never pruned).

        :return: Number of nodes removed (whole subtrees go with their top node).
        """
        self._check_built("prune")
        cfg = self.config
        alive_depths = np.where(self._alive[: self._next_id], self._depth[: self._next_id], -1)
        crowded = (alive_depths >= 0) & (alive_depths < cfg.prune_depth)
        crowded &= self._n_children[: self._next_id] > cfg.prune_width
        candidates = np.flatnonzero(crowded)
        removed = 0
        # Shallow first: a deeper candidate inside a dropped subtree is then skipped.
        for node in candidates[np.argsort(self._depth[candidates], kind="stable")]:
            if not self._alive[node]:
                continue
            children = np.array(self._children(node))
            # Fewest visits go first (Section 4.2.1); among equally rare children the lower value goes first.
            order = np.lexsort((self._q[children], self._visits[children]))
            for child in children[order[: len(children) - cfg.prune_width]]:
                removed += self._remove_subtree(int(child))
        return removed

    def match(self, trajectory: Trajectory) -> list[NodeSnapshot]:
        """
        The existing nodes along a trajectory's path, by :meth:`insert`'s matching rules, without changing the tree.

        :param trajectory: The episode to follow.
        :return: Snapshots from depth 0 to the deepest matched node (empty when the first state matches nothing).
        """
        return [self._snapshot(node) for node in self._matched_nodes(trajectory, "match")]

    def best_returns(self, trajectory: Trajectory) -> np.ndarray:
        """
        The best discounted return-to-go the tree holds from each step's matched node (an episodic-memory lower
        bound on the value, as in EMC), without changing the tree.

        :param trajectory: The episode to follow.
        :return: ``[T]``; NaN from the first step that matches no node on.
        """
        nodes = self._matched_nodes(trajectory, "best_returns")[: trajectory.length]
        out = np.full(trajectory.length, np.nan)
        out[: len(nodes)] = self._best[nodes]
        return out

    def _matched_nodes(self, trajectory: Trajectory, what: str) -> list[int]:
        """The existing nodes along a trajectory's path, by :meth:`insert`'s matching rules (depth 0 first)."""
        check_layout(trajectory, self._check_built(what))
        node, path = _ROOT, []
        for depth in range(min(trajectory.length, self.config.max_depth) + 1):
            key = _START_EDGE if depth == 0 else trajectory.actions[depth - 1].tobytes()
            child = self._match(self._edges[node].get(key), depth, trajectory.state[depth], label=-1)
            if child is None:
                break
            path.append(child)
            node = child
        return path

    def stats(self) -> dict[str, float]:
        """Logged figures: ``tree_nodes``, ``tree_depth``, ``tree_leaves``, ``tree_max_width`` and ``tree_episodes``."""
        if not self.is_built:
            return dict.fromkeys(("tree_nodes", "tree_depth", "tree_leaves", "tree_max_width", "tree_episodes"), 0.0)
        alive = np.flatnonzero(self._alive[: self._next_id])
        alive = alive[alive != _ROOT]
        widths = [len(self._edges[node]) for node in alive]
        return {
            "tree_nodes": float(self.n_nodes),
            "tree_depth": float(self.depth),
            "tree_leaves": float(np.count_nonzero(self._n_children[alive] == 0)),
            "tree_max_width": float(max(widths, default=0)),
            "tree_episodes": float(self._visits[_ROOT]),
        }

    # ------------------------------------------------------------------ storage

    def _allocate(self, layout: tuple[int, int, int]) -> None:
        """Empty storage for this layout: the root alone."""
        n_agents, obs_dim, state_dim = layout
        capacity = min(self.config.max_nodes + 1, 1024)
        self._layout = layout
        self._depth = np.zeros(capacity, dtype=np.int64)
        self._parent = np.zeros(capacity, dtype=np.int64)
        self._visits = np.zeros(capacity, dtype=np.int64)
        self._q = np.zeros(capacity, dtype=np.float64)
        self._best = np.full(capacity, -np.inf)
        self._reward = np.zeros(capacity, dtype=np.float64)
        self._label = np.zeros(capacity, dtype=np.int64)
        self._alive = np.zeros(capacity, dtype=bool)
        self._n_children = np.zeros(capacity, dtype=np.int64)
        self._action = np.zeros((capacity, n_agents), dtype=np.int64)
        # One float32 row per node id, allocated on first use and kept for reuse when its node is removed.
        self._centroid: list[np.ndarray] = [np.zeros(state_dim, dtype=np.float32)]
        self._obs_mean: list[np.ndarray] = [np.zeros((n_agents, obs_dim), dtype=np.float32)]
        self._edges: list[dict[bytes, list[int]]] = [{}]
        self._free: list[int] = []
        self._depth_counts = np.zeros(self.config.max_depth + 1, dtype=np.int64)
        self._n_alive = 0
        self._next_id = 1
        self._depth[_ROOT], self._label[_ROOT], self._alive[_ROOT] = -1, -1, True

    def _grow(self) -> None:
        capacity = min(2 * len(self._alive), self.config.max_nodes + 1)
        for name in ("_depth", "_parent", "_visits", "_q", "_best", "_reward", "_label", "_alive", "_n_children"):
            old = getattr(self, name)
            new = np.zeros(capacity, dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)
        old = self._action
        self._action = np.zeros((capacity, old.shape[1]), dtype=old.dtype)
        self._action[: len(old)] = old

    def _new_node(self, parent: int, key: bytes, action: np.ndarray | None, depth: int, label: int) -> int | None:
        """A new empty child of ``parent`` under edge ``key`` (evicting leaves at the cap); ``None`` if no room."""
        if self._n_alive >= self.config.max_nodes and not self._evict(protected=parent):
            return None
        if self._free:
            node = self._free.pop()
        else:
            if self._next_id == len(self._alive):
                self._grow()
            node = self._next_id
            self._next_id += 1
            self._edges.append({})
            self._centroid.append(np.zeros(self._centroid[_ROOT].shape, dtype=np.float32))
            self._obs_mean.append(np.zeros(self._obs_mean[_ROOT].shape, dtype=np.float32))
        self._depth[node], self._parent[node], self._label[node] = depth, parent, label
        self._visits[node], self._q[node], self._reward[node] = 0, 0.0, 0.0
        self._best[node] = -np.inf
        self._alive[node], self._n_children[node] = True, 0
        self._action[node] = 0 if action is None else action
        self._edges[node] = {}
        self._edges[parent].setdefault(key, []).append(node)
        self._n_children[parent] += 1
        self._depth_counts[depth] += 1
        self._n_alive += 1
        return node

    def _remove_subtree(self, top: int) -> int:
        """Delete a node and everything below it; return how many nodes went."""
        parent = int(self._parent[top])
        key = _START_EDGE if parent == _ROOT else self._action[top].tobytes()
        siblings = self._edges[parent][key]
        siblings.remove(top)
        if not siblings:
            del self._edges[parent][key]  # the edge slot is free again
        self._n_children[parent] -= 1
        stack, removed = [top], 0
        while stack:
            node = stack.pop()
            for children in self._edges[node].values():
                stack.extend(children)
            self._edges[node] = {}
            self._alive[node] = False
            self._depth_counts[self._depth[node]] -= 1
            self._free.append(node)
            removed += 1
        self._n_alive -= removed
        return removed

    def _evict(self, protected: int) -> bool:
        """Drop a batch of the least visited leaves (never ``protected``); ``False`` when none can go."""
        ids = np.arange(self._next_id)
        leaves = ids[self._alive[ids] & (self._n_children[ids] == 0) & (ids != _ROOT) & (ids != protected)]
        if len(leaves) == 0:
            return False
        batch = max(1, int(self.config.max_nodes * _EVICT_FRACTION))
        # Least visited first, oldest id first among equals.
        order = np.lexsort((leaves, self._visits[leaves]))
        for leaf in leaves[order[:batch]]:
            self._remove_subtree(int(leaf))
        return True

    def _children(self, node: int) -> list[int]:
        return [child for children in self._edges[node].values() for child in children]

    def _snapshot(self, node: int) -> NodeSnapshot:
        return NodeSnapshot(
            node_id=node,
            depth=int(self._depth[node]),
            visits=int(self._visits[node]),
            value=float(self._q[node]),
            reward=float(self._reward[node]),
            action=None if self._depth[node] == 0 else self._action[node].copy(),
            centroid=self._centroid[node].copy(),
            obs_mean=self._obs_mean[node].copy(),
            n_edges=len(self._edges[node]),
            n_children=int(self._n_children[node]),
            best_return=float(self._best[node]),
        )

    # ------------------------------------------------------------------ walking, backing up, selecting

    def _match(self, children: list[int] | None, depth: int, state: np.ndarray, label: int) -> int | None:
        """The child under one edge that ``state`` falls into, or ``None`` when it needs a new node."""
        if not children:
            return None
        if label >= 0:
            # Building: the k-means label is the node's identity under the edge (Fig. 3, left).
            return next((child for child in children if self._label[child] == label), None)
        centroids = np.stack([self._centroid[child] for child in children]).astype(np.float64)
        gaps = np.linalg.norm(centroids - state, axis=1)
        best = int(np.argmin(gaps))
        assert self._clustering is not None, "matched in a built tree"
        limit = self._clustering.threshold(depth) + _MATCH_RTOL * float(np.linalg.norm(state))
        return children[best] if gaps[best] <= limit else None

    def _lay(self, trajectory: Trajectory, labels: np.ndarray | None) -> InsertResult:
        """
        Walk a trajectory from the root and back-propagate along the walked route.

        With ``labels`` (building) the whole path is laid in, matched by cluster label; without (inserting)
        the walk matches by distance and stops after its first expansion.
        """
        building = labels is not None
        steps = min(trajectory.length, self.config.max_depth)
        node, route = _ROOT, []
        matched_depth, expanded_depth = 0, None
        for depth in range(steps + 1):
            if depth == 0:
                key, action = _START_EDGE, None
            else:
                action = trajectory.actions[depth - 1]
                key = action.tobytes()
            children = self._edges[node].get(key)
            if children is None and depth > 0 and len(self._edges[node]) >= self.config.sample_width:
                break  # joint-action sampling: a full node takes no new joint action
            label = int(labels[depth]) if labels is not None else -1
            child = self._match(children, depth, trajectory.state[depth], label)
            if child is None:
                child = self._new_node(node, key, action, depth, label)
                if child is None:
                    break  # no evictable leaf left under max_nodes
                if expanded_depth is None:
                    expanded_depth = depth
            elif expanded_depth is None:
                matched_depth = depth
            route.append(child)
            node = child
            if expanded_depth is not None and not building:
                break  # Algorithm 2: one expansion per insertion
        self._backpropagate(route, trajectory)
        return InsertResult(expanded_depth is not None, expanded_depth, matched_depth, self._n_alive)

    def _backpropagate(self, route: list[int], trajectory: Trajectory) -> None:
        """Visit counts, running means and values along a walked route (route[i] is at depth i)."""
        if not route:
            return
        self._visits[_ROOT] += 1
        ids = np.array(route)
        n = self._visits[ids]
        length = len(route)
        for depth, node in enumerate(route):
            # Running means c <- (c·n + s)/(n+1), in place; the paper's Eq. 6 drops the "+ s" (a typo).
            for row, sample in (
                (self._centroid[node], trajectory.state[depth]),
                (self._obs_mean[node], trajectory.obs[depth]),
            ):
                row *= n[depth]
                row += sample
                row /= n[depth] + 1
        # r_{p→c}: running mean of the rewards on the edge into each node below depth 0.
        self._reward[ids[1:]] += (trajectory.rewards[: length - 1] - self._reward[ids[1:]]) / (n[1:] + 1)
        self._visits[ids] = n + 1
        gamma = self.config.gamma
        deepest = len(route) - 1
        # The return-to-go from each node's step on (0 at a node after the last step).
        to_go = np.append(trajectory.returns(gamma), 0.0)[: len(route)]
        self._best[ids] = np.maximum(self._best[ids], to_go)
        # The deepest node's target is the discounted return from its step on (a new node starts with it).
        target = float(to_go[deepest])
        for depth in range(deepest, -1, -1):
            node = route[depth]
            if depth < deepest:
                child = route[depth + 1]
                target = self._reward[child] + gamma * self._q[child]
            # Eq. 8 with weight 1/n on the new target (n = visits after this one): the first visit takes the
            # target as is (docs/paper-choices.md); "λ = 1/n on the old value" would ignore a node's first target.
            self._q[node] += (target - self._q[node]) / self._visits[node]

    def _descend(self, noise: str, rng: np.random.Generator) -> Route:
        """One greedy sampled-PUCB walk from the root to a leaf (Eq. 9)."""
        cfg = self.config
        node, path = _ROOT, []
        while True:
            children = self._children(node)
            if node == _ROOT:
                children = [child for child in children if self._n_children[child] > 0]
            if not children:
                break
            ids = np.array(children)
            visits = self._visits[ids].astype(np.float64)
            parent_visits = float(max(self._visits[node], 1))
            values = self._q[ids] if node == _ROOT else self._reward[ids] + cfg.gamma * self._q[ids]
            prior = visits / parent_visits
            if noise == "dirichlet":
                # AlphaZero-style exploration: mix the visit share with Dirichlet noise.
                dirichlet = rng.dirichlet(np.full(len(ids), DIRICHLET_ALPHA))
                prior = (1.0 - cfg.route_noise_scale) * prior + cfg.route_noise_scale * dirichlet
            scores = sampled_pucb(values, visits, parent_visits, cfg.c_ucb, prior)
            if noise == "gumbel":
                scores = scores + rng.gumbel(0.0, cfg.route_noise_scale, size=len(ids))
            node = int(ids[np.argmax(scores)])
            path.append(node)
        if len(path) < 2:
            raise RuntimeError("The tree holds no transition to route (every depth-0 node is a leaf)")
        nxt = np.array(path[1:])
        obs_means = np.stack([self._obs_mean[node] for node in path])
        return Route(obs=obs_means[:-1], actions=self._action[nxt], next_obs=obs_means[1:], rewards=self._reward[nxt])

    def _check_built(self, what: str) -> tuple[int, int, int]:
        """:return: The built ``(n_agents, obs_dim, state_dim)``; an unbuilt tree raises, naming ``what`` needed it."""
        if self._layout is None:
            raise RuntimeError(f"TrajectoryTree.{what} needs a built tree: call build(trajectories) first")
        return self._layout
