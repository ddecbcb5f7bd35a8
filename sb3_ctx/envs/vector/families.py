"""
The suite's families for the vector backend: spread-N, tag-N and reference-N.

Each mirrors its mpe2 scenario (mpe2's ``simple_spread`` and ``simple_reference``, the suite's
:mod:`sb3_ctx.envs.tag` and :mod:`sb3_ctx.envs.reference`): the same entities in the same order,
the same reset draws from the same generator in the same order, and the same reward and observation
formulas, computed for every world at once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sb3_ctx.envs.reference import MIN_VOCABULARY, landmark_colors
from sb3_ctx.envs.spread_variants import SPARSE_RADIUS, fixed_starts
from sb3_ctx.envs.tag import boundary_penalty
from sb3_ctx.envs.vector.physics import DAMPING, DIM_P, DT, MOVES, Bodies
from sb3_ctx.envs.vector.scenario import (
    DEFAULT_SENSITIVITY,
    ObsLayout,
    VecScenario,
    others_index,
    pair_distances,
    put_xy,
    relative,
)

# Entity sizes: mpe2's Entity default, simple_spread's agents, simple_tag's predators, prey and obstacles.
DEFAULT_SIZE = 0.05
SPREAD_AGENT_SIZE = 0.15
PREDATOR_SIZE, PREDATOR_ACCEL, PREDATOR_MAX_SPEED = 0.075, 3.0, 1.0
PREY_SIZE, PREY_ACCEL, PREY_MAX_SPEED = 0.05, 4.0, 1.3
OBSTACLE_SIZE, N_OBSTACLES, OBSTACLE_RANGE = 0.2, 2, 0.9
# simple_reference's landmark colours (reference-2).
SHIPPED_REFERENCE_COLORS = np.array([[0.75, 0.25, 0.25], [0.25, 0.75, 0.25], [0.25, 0.25, 0.75]])


def _bodies(size: list[float], movable: int, collide: list[bool], max_speed: list[float] | None = None) -> Bodies:
    """Bodies of unit mass (mpe2's ``initial_mass``); ``max_speed`` defaults to none (``inf``)."""
    n_entities = len(size)
    speeds = np.full(n_entities, np.inf) if max_speed is None else np.array(max_speed, dtype=np.float64)
    return Bodies(np.array(size), movable, np.array(collide), speeds, np.ones(n_entities))


class SpreadScenario(VecScenario):
    """
    mpe2's ``simple_spread``: N silent agents that collide, N landmarks.

    :param n_envs: Worlds.
    :param n_agents: N.
    :param local_ratio: Weight of the local (collision) reward against the global (coverage) one.
    :param n_starts: K of ``spread-N-fixed-K`` (each reset picks one of K fixed starts), ``None`` for random starts.
    :param sparse: ``spread-N-sparse``'s reward: 1 for every agent while every landmark is covered, else 0.
    """

    def __init__(
        self, n_envs: int, n_agents: int, local_ratio: float, n_starts: int | None = None, sparse: bool = False
    ) -> None:
        n = n_agents
        bodies = _bodies([SPREAD_AGENT_SIZE] * n + [DEFAULT_SIZE] * n, n, [True] * n + [False] * n)
        blocks = [("vel", (DIM_P,)), ("pos", (DIM_P,)), ("landmarks", (n, DIM_P)), ("others", (n - 1, DIM_P))]
        blocks.append(("comm", (n - 1, 2)))  # the others' (silent, so zero) utterances
        super().__init__(n_envs, n, bodies, ObsLayout(n_envs, n, blocks), 2, True, DEFAULT_SENSITIVITY)
        self.local_ratio = local_ratio
        self._others = others_index(n)
        self._collision_dist = SPREAD_AGENT_SIZE + SPREAD_AGENT_SIZE
        self.starts = None if n_starts is None else fixed_starts(n, n_starts)
        self.sparse = sparse

    def _draw(self, env: int, rng: np.random.Generator) -> np.ndarray:
        """Agents' positions, then the landmarks', each ``uniform(-1, 1, 2)`` (or one of the fixed starts)."""
        if self.starts is not None:
            return self.starts[int(rng.integers(len(self.starts)))]
        return rng.uniform(-1, +1, (2 * self.n_agents, DIM_P))

    def _geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """:return: ``landmark_k - agent_i`` and ``agent_j - agent_i``, both ``[2, n_envs, i, k or j]``."""
        n, pos = self.n_agents, self.world.pos
        agents = pos[:, :n]
        return relative(pos[:, n:], agents), relative(agents, agents)

    def _rewards(self, geometry: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        to_landmarks, to_agents = geometry
        if self.sparse:
            covered = (pair_distances(to_landmarks).min(axis=1) < SPARSE_RADIUS).all(axis=1)
            return np.repeat(covered.astype(np.float64)[:, None], self.n_agents, axis=1)
        # Local: -1 per other agent in contact (an agent's distance to itself, 0, is taken off).
        collisions = (pair_distances(to_agents) < self._collision_dist).sum(axis=2) - 1
        local = -collisions.astype(np.float64)
        # Global: minus the sum over landmarks of the nearest agent's distance.
        coverage = -pair_distances(to_landmarks).min(axis=1).sum(axis=1)
        return coverage[:, None] * (1 - self.local_ratio) + local * self.local_ratio

    def _observe(self, geometry: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        to_landmarks, to_agents = geometry
        views, n = self.layout.views, self.n_agents
        views["vel"][...] = self.world.vel[:, :n]
        views["pos"][...] = self.world.pos[:, :n]
        put_xy(views["landmarks"], to_landmarks)
        put_xy(views["others"], to_agents[:, :, np.arange(n)[:, None], self._others])
        return self.layout.buffer


class TagScenario(VecScenario):
    """
    The suite's tag (:mod:`sb3_ctx.envs.tag`): N predators, one scripted prey, two obstacles.

    :param n_envs: Worlds.
    :param n_agents: Predators.
    :param prey_policy: A key of :data:`VECTOR_PREY_MOVES`: ``"heuristic"`` (the flee policy) or ``"random"``.
    """

    def __init__(self, n_envs: int, n_agents: int, prey_policy: str) -> None:
        n = n_agents
        bodies = _bodies(
            [PREDATOR_SIZE] * n + [PREY_SIZE] + [OBSTACLE_SIZE] * N_OBSTACLES,
            n + 1,
            [True] * (n + 1 + N_OBSTACLES),
            [PREDATOR_MAX_SPEED] * n + [PREY_MAX_SPEED] + [np.inf] * N_OBSTACLES,
        )
        blocks = [
            ("vel", (DIM_P,)),
            ("pos", (DIM_P,)),
            ("obstacles", (N_OBSTACLES, DIM_P)),
            ("others", (n - 1, DIM_P)),
            ("prey_pos", (DIM_P,)),
            ("prey_vel", (DIM_P,)),
        ]
        super().__init__(n_envs, n, bodies, ObsLayout(n_envs, n, blocks), 2, True, PREDATOR_ACCEL)
        self.prey_policy = prey_policy
        self._others = others_index(n)
        self._prey_moves = MOVES * PREY_ACCEL  # :func:`sb3_ctx.envs.tag._move_action`
        self._catch_dist = PREY_SIZE + PREDATOR_SIZE  # mpe2's is_collision(prey, predator)

    def _draw(self, env: int, rng: np.random.Generator) -> np.ndarray:
        """Predators' and the prey's positions ``uniform(-1, 1, 2)``, then the obstacles' ``uniform(-0.9, 0.9, 2)``."""
        agents = rng.uniform(-1, +1, (self.n_agents + 1, DIM_P))
        return np.concatenate([agents, rng.uniform(-OBSTACLE_RANGE, +OBSTACLE_RANGE, (N_OBSTACLES, DIM_P))])

    def _flee_moves(self) -> np.ndarray:
        """:func:`sb3_ctx.envs.tag.flee_policy` for every world: ``[n_envs]`` moves."""
        n, pos, vel = self.n_agents, self.world.pos, self.world.vel
        keep = 1.0 - DAMPING
        prey_pos, prey_vel = pos[:, n, None], vel[:, n, None]  # [B, 1, 2]
        next_vel = prey_vel * keep + MOVES * (PREY_ACCEL / 1.0 * DT)  # [B, 5, 2]; the prey's mass is 1
        speed = np.linalg.norm(next_vel, axis=2, keepdims=True)
        capped = next_vel / np.maximum(speed, 1e-12) * PREY_MAX_SPEED
        next_vel = np.where(speed > PREY_MAX_SPEED, capped, next_vel)
        ahead = prey_pos + (prey_vel + next_vel) * DT  # [B, 5, 2]
        predators = pos[:, :n] + vel[:, :n] * (DT * (1.0 + keep))  # [B, N, 2]
        nearest = np.linalg.norm(ahead[:, :, None, :] - predators[:, None, :, :], axis=3).min(axis=2)
        score = nearest - boundary_penalty(np.abs(ahead)).sum(axis=2)
        return np.argmax(score, axis=1)

    def scripted_forces(self, action_force: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """The prey's move, chosen from the state before the step (its row follows the predators')."""
        moves = VECTOR_PREY_MOVES[self.prey_policy](self, rngs)
        action_force[:, self.n_agents] = self._prey_moves[moves]

    def _geometry(self) -> np.ndarray:
        """:return: ``entity_j - predator_i``, ``[2, n_envs, i, j]`` over all entities ``j``."""
        return relative(self.world.pos, self.world.pos[:, : self.n_agents])

    def _rewards(self, geometry: np.ndarray) -> np.ndarray:
        # Every predator gets +10 for each predator touching the prey.
        caught = (pair_distances(geometry[..., self.n_agents]) < self._catch_dist).sum(axis=1)
        return np.repeat(10.0 * caught[:, None], self.n_agents, axis=1)

    def _observe(self, geometry: np.ndarray) -> np.ndarray:
        views, n, world = self.layout.views, self.n_agents, self.world
        views["vel"][...] = world.vel[:, :n]
        views["pos"][...] = world.pos[:, :n]
        put_xy(views["obstacles"], geometry[..., n + 1 :])
        put_xy(views["others"], geometry[:, :, np.arange(n)[:, None], self._others])
        put_xy(views["prey_pos"], geometry[..., n])
        views["prey_vel"][...] = world.vel[:, n, None]
        return self.layout.buffer


#: Each prey policy of :data:`sb3_ctx.envs.tag.PREY_POLICIES` for every world at once: ``[n_envs]`` moves.
VECTOR_PREY_MOVES: dict[str, Callable[[TagScenario, list[np.random.Generator]], np.ndarray]] = {
    "heuristic": lambda scenario, rngs: scenario._flee_moves(),
    # One draw from each world's generator, as :func:`sb3_ctx.envs.tag.random_policy` does.
    "random": lambda scenario, rngs: np.array([int(rng.integers(len(MOVES))) for rng in rngs]),
}


class ReferenceScenario(VecScenario):
    """
    reference-N: mpe2's ``simple_reference`` for N = 2, :mod:`sb3_ctx.envs.reference` for N > 2.

    Speaker ``i`` knows the target landmark (``goal_b``) of its listener ``i + 1 mod N`` and is
    rewarded by that listener's distance to it; for N > 2 also -1 per agent it touches and minus its
    distance outside ``[-1, 1]^2``, and it observes its position and the others'.

    :param n_envs: Worlds.
    :param n_agents: N.
    :param local_ratio: Weight of the local reward against the global (mean) one.
    """

    def __init__(self, n_envs: int, n_agents: int, local_ratio: float) -> None:
        n = n_agents
        self.shipped = n == 2
        n_landmarks = 3 if self.shipped else n + 2
        dim_c = MIN_VOCABULARY if self.shipped else max(MIN_VOCABULARY, n_landmarks)
        collide = not self.shipped
        bodies = _bodies([DEFAULT_SIZE] * (n + n_landmarks), n, [collide] * n + [False] * n_landmarks)
        blocks: list[tuple[str, tuple[int, ...]]] = [("vel", (DIM_P,))]
        if not self.shipped:
            blocks.append(("pos", (DIM_P,)))
        blocks.append(("landmarks", (n_landmarks, DIM_P)))
        if not self.shipped:
            blocks.append(("others", (n - 1, DIM_P)))
        blocks += [("color", (3,)), ("comm", (n - 1, dim_c))]
        super().__init__(n_envs, n, bodies, ObsLayout(n_envs, n, blocks), dim_c, False, DEFAULT_SENSITIVITY)
        self.local_ratio = local_ratio
        self.n_landmarks = n_landmarks
        self.colors = SHIPPED_REFERENCE_COLORS if self.shipped else np.array(landmark_colors(n_landmarks))
        #: int ``[n_envs, N]``: each speaker's ``goal_b``, the landmark its listener should reach.
        self.goals = np.zeros((n_envs, n), dtype=np.intp)
        self._listeners = (np.arange(n) + 1) % n
        self._others = others_index(n)
        self._collision_dist = DEFAULT_SIZE + DEFAULT_SIZE

    def _draw(self, env: int, rng: np.random.Generator) -> np.ndarray:
        """Each speaker's target ``integers(n_landmarks)``, then agents' and landmarks' positions ``uniform(-1, 1)``."""
        self.goals[env] = rng.integers(self.n_landmarks, size=self.n_agents)
        return rng.uniform(-1, +1, (self.n_agents + self.n_landmarks, DIM_P))

    def _geometry(self) -> tuple[np.ndarray, np.ndarray | None]:
        """:return: ``landmark_k - agent_i`` and (N > 2) ``agent_j - agent_i``, ``[2, n_envs, i, k or j]``."""
        n, pos = self.n_agents, self.world.pos
        agents = pos[:, :n]
        return relative(pos[:, n:], agents), None if self.shipped else relative(agents, agents)

    def _rewards(self, geometry: tuple[np.ndarray, np.ndarray | None]) -> np.ndarray:
        _, to_agents = geometry
        n, pos = self.n_agents, self.world.pos
        targets = np.take_along_axis(pos[:, n:], self.goals[:, :, None], axis=1)  # [B, N, 2]
        local = -pair_distances(np.moveaxis(pos[:, self._listeners] - targets, -1, 0))
        if to_agents is not None:
            local -= (pair_distances(to_agents) < self._collision_dist).sum(axis=2) - 1
            outside = np.maximum(np.abs(pos[:, :n]) - 1.0, 0.0)
            local -= pair_distances(np.moveaxis(outside, -1, 0))  # the window penalty
        global_reward = local.sum(axis=1, keepdims=True) / n
        return global_reward * (1 - self.local_ratio) + local * self.local_ratio

    def _observe(self, geometry: tuple[np.ndarray, np.ndarray | None]) -> np.ndarray:
        to_landmarks, to_agents = geometry
        views, n, world = self.layout.views, self.n_agents, self.world
        rows = np.arange(n)[:, None]
        views["vel"][...] = world.vel[:, :n]
        if to_agents is not None:
            views["pos"][...] = world.pos[:, :n]
            put_xy(views["others"], to_agents[:, :, rows, self._others])
        put_xy(views["landmarks"], to_landmarks)
        views["color"][...] = self.colors[self.goals]
        views["comm"][...] = world.comm[:, self._others]
        return self.layout.buffer


#: ``scenario(n_envs, params, overrides)`` of each MPE family: its parsed id and its own overrides.
SCENARIOS: dict[str, Callable[[int, dict[str, Any], dict[str, Any]], VecScenario]] = {
    "spread": lambda n_envs, params, own: SpreadScenario(
        n_envs, params["n"], own["local_ratio"], params["fixed"], params["sparse"]
    ),
    "tag": lambda n_envs, params, own: TagScenario(n_envs, params["n"], own["prey_policy"]),
    "reference": lambda n_envs, params, own: ReferenceScenario(n_envs, params["n"], own["local_ratio"]),
}
