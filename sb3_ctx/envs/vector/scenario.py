"""
What a task family supplies to the vector backend: its world layout, reset draws, rewards and observations.

The physics is :class:`~sb3_ctx.envs.vector.physics.BatchedWorld`'s, one implementation for every
family; a :class:`VecScenario` turns discrete actions into forces and utterances as mpe2's
``SimpleEnv._set_action`` does, and reads rewards and observations off the batched world as the
family's mpe2 scenario does, for all worlds at once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from sb3_ctx.envs.vector.physics import DIM_P, MOVES, N_MOVES, BatchedWorld, Bodies, view_as

# mpe2's discrete-action sensitivity for an agent whose ``accel`` is ``None``.
DEFAULT_SENSITIVITY = 5.0


class ObsLayout:
    """
    A float64 observation buffer ``[n_envs, n_agents, obs_dim]`` and named views of its blocks.

    :param n_envs: Worlds.
    :param n_agents: Agents.
    :param blocks: ``(name, shape)`` of each block in order, e.g. ``("landmarks", (3, 2))``; a block
        of shape ``(k, 2)`` fills ``2 k`` observation entries.
    """

    def __init__(self, n_envs: int, n_agents: int, blocks: list[tuple[str, tuple[int, ...]]]) -> None:
        sizes = [int(np.prod(shape)) for _, shape in blocks]
        self.obs_dim = sum(sizes)
        #: The buffer; blocks nobody writes (silent agents' utterances) stay 0.
        self.buffer = np.zeros((n_envs, n_agents, self.obs_dim))
        self.views: dict[str, np.ndarray] = {}
        start = 0
        for (name, shape), size in zip(blocks, sizes):
            self.views[name] = view_as(self.buffer[:, :, start : start + size], (n_envs, n_agents, *shape))
            start += size


def others_index(n_agents: int) -> np.ndarray:
    """
    :param n_agents: Agents.
    :return: int ``[n_agents, n_agents - 1]``: row ``i`` lists the other agents in order, as mpe2's
        ``[other for other in world.agents if other is not agent]``.
    """
    index = np.arange(n_agents)
    return np.array([np.delete(index, i) for i in range(n_agents)], dtype=np.intp).reshape(n_agents, n_agents - 1)


def relative(targets: np.ndarray, origins: np.ndarray) -> np.ndarray:
    """
    ``target_k - origin_i`` for every pair, component-major (numpy's inner loops then run over ``k``).

    :param targets: ``[n_envs, K, 2]`` positions.
    :param origins: ``[n_envs, I, 2]`` positions.
    :return: ``[2, n_envs, I, K]``.
    """
    out = np.empty((DIM_P, origins.shape[0], origins.shape[1], targets.shape[1]))
    for axis in range(DIM_P):
        np.subtract(targets[:, None, :, axis], origins[:, :, None, axis], out=out[axis])
    return out


def pair_distances(delta: np.ndarray) -> np.ndarray:
    """
    mpe2's ``np.sqrt(np.sum(np.square(delta_pos)))``, element-wise over component-major differences.

    :param delta: ``[2, ...]`` differences of positions.
    :return: ``[...]`` distances.
    """
    return np.sqrt(np.square(delta[0]) + np.square(delta[1]))


def put_xy(view: np.ndarray, delta: np.ndarray) -> None:
    """
    Write component-major ``delta`` ``[2, ...]`` into an observation block ``[..., 2]``, one component at a time.

    :param view: The block.
    :param delta: Its values.
    """
    for axis in range(DIM_P):
        view[..., axis] = delta[axis]


class VecScenario(ABC):
    """
    One task family for ``n_envs`` worlds.

    Subclasses build :attr:`world` and :attr:`layout`, and supply the reset draws
    (:meth:`_draw`), the geometry shared by rewards and observations (:meth:`_geometry`),
    :meth:`_rewards` and :meth:`_observe`.

    :param n_envs: Worlds.
    :param n_agents: Learning agents (the first entities of the world).
    :param bodies: The world's entities.
    :param layout: The observation buffer.
    :param dim_c: Utterance size (mpe2's ``world.dim_c``).
    :param silent: Whether the agents are silent (then an action is only a move).
    :param sensitivity: The agents' action scale (mpe2's ``agent.accel``, 5 when ``None``).
    """

    def __init__(
        self,
        n_envs: int,
        n_agents: int,
        bodies: Bodies,
        layout: ObsLayout,
        dim_c: int,
        silent: bool,
        sensitivity: float,
    ) -> None:
        self.n_envs = n_envs
        self.n_agents = n_agents
        self.world = BatchedWorld(n_envs, bodies, n_agents, dim_c)
        self.layout = layout
        self.obs_dim = layout.obs_dim
        self.silent = silent
        #: Discrete actions: mpe2's ``move + 5 * word`` (just the move when silent).
        self.n_actions = N_MOVES if silent else N_MOVES * dim_c
        self._move_force = MOVES * sensitivity  # mpe2: the unit move, then ``u *= sensitivity``
        self._words = np.eye(dim_c)
        self._action_force = np.zeros((n_envs, bodies.movable, 2))

    @abstractmethod
    def _draw(self, env: int, rng: np.random.Generator) -> np.ndarray:
        """
        Draw world ``env``'s new episode from ``rng``: what mpe2's ``reset_world`` draws, in its order.

        :param env: The world (for per-episode state the scenario keeps, e.g. goals).
        :param rng: That world's generator.
        :return: The entities' positions ``[n_entities, 2]``.
        """

    def reset_envs(self, envs: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """
        Start a new episode in some worlds (velocities and utterances 0, positions drawn).

        :param envs: Which worlds.
        :param rngs: All worlds' generators (world ``b`` draws from ``rngs[b]``).
        """
        self.world.reset_envs(envs)
        self.world.pos[envs] = np.stack([self._draw(env, rngs[env]) for env in envs.tolist()])

    def scripted_forces(self, action_force: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """
        Fill in the action forces of scripted entities (none by default), from the state before the step.

        :param action_force: ``[n_envs, n_movable, 2]``; the agents' rows are already set.
        :param rngs: The worlds' generators.
        """
        return

    def step(self, actions: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """
        mpe2's ``_execute_world_step`` up to the rewards: set actions, step the physics, update the utterances.

        :param actions: Valid int ``[n_envs, n_agents]``.
        :param rngs: The worlds' generators.
        """
        force = self._action_force
        force[:, : self.n_agents] = self._move_force[actions if self.silent else actions % N_MOVES]
        self.scripted_forces(force, rngs)
        self.world.step(force)
        if not self.silent:
            self.world.comm[...] = self._words[actions // N_MOVES]

    @abstractmethod
    def _geometry(self) -> Any:
        """:return: Whatever :meth:`_rewards` and :meth:`_observe` share (relative positions, ...)."""

    @abstractmethod
    def _rewards(self, geometry: Any) -> np.ndarray:
        """:return: float64 ``[n_envs, n_agents]``: each agent's mpe2 reward (``local_ratio`` mixed in)."""

    @abstractmethod
    def _observe(self, geometry: Any) -> np.ndarray:
        """:return: :attr:`layout`'s buffer, filled with every agent's float64 observation."""

    def observe(self) -> np.ndarray:
        """:return: float64 ``[n_envs, n_agents, obs_dim]`` (the layout's buffer: copy what you keep)."""
        return self._observe(self._geometry())

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """:return: The agents' rewards (a new array) and observations (the layout's buffer) after a step."""
        geometry = self._geometry()
        return self._rewards(geometry), self._observe(geometry)

    def terminal(self) -> np.ndarray:
        """:return: bool ``[n_envs]``: mpe2's ``is_terminal`` (never, for the suite's settings)."""
        return np.zeros(self.n_envs, dtype=bool)
