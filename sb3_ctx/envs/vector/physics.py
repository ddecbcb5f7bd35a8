"""
mpe2's ``World.step`` physics for a batch of worlds, as numpy array operations.

One :class:`BatchedWorld` holds ``n_envs`` copies of one world layout (the same entities with the same
sizes, speeds and masses, in the same order as mpe2's ``world.entities``), and steps them all at once:
action forces, pairwise contact forces between collide-able entities, damping and integration with the
speed cap. The arithmetic is mpe2's, operation for operation and in mpe2's order (float64), so that a
world stepped here stays bit-identical to the same world stepped by mpe2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mpe2._mpe_utils.core import World

# mpe2's world constants, read from mpe2 itself so they follow it.
_MPE2_WORLD = World()
DT: float = _MPE2_WORLD.dt
DAMPING: float = _MPE2_WORLD.damping
CONTACT_FORCE: float = _MPE2_WORLD.contact_force
CONTACT_MARGIN: float = _MPE2_WORLD.contact_margin
DIM_P: int = _MPE2_WORLD.dim_p

# Discrete MPE moves as unit directions, in mpe2's order: no-op, left, right, down, up.
MOVES = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
N_MOVES = len(MOVES)


def view_as(array: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """
    Reshape ``array`` without copying (a copy would make writes through the result go nowhere).

    :param array: A (possibly strided) view.
    :param shape: The new shape.
    :return: A view of ``array``'s memory with that shape.
    :raises ValueError: If the reshape needs a copy.
    """
    view = array.reshape(shape)
    if view.size and not np.shares_memory(view, array):
        raise ValueError(f"cannot view an array of shape {array.shape} as {shape} without copying")
    return view


def _span(indices: np.ndarray) -> slice | np.ndarray:
    """A slice when ``indices`` are consecutive (basic indexing is cheaper), else the index array."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


@dataclass(frozen=True)
class Bodies:
    """
    The static properties of a world's entities, in mpe2's ``world.entities`` order.

    The movable entities (the agents, scripted ones included) must come first.

    :param size: Radius of each entity.
    :param movable: How many entities (a prefix) move.
    :param collide: Whether each entity takes part in contacts.
    :param max_speed: Speed cap of each entity; ``inf`` where mpe2's is ``None``.
    :param mass: Mass of each entity.
    """

    size: np.ndarray
    movable: int
    collide: np.ndarray
    max_speed: np.ndarray
    mass: np.ndarray

    @property
    def n_entities(self) -> int:
        """:return: How many entities the world has."""
        return len(self.size)


class BatchedWorld:
    """
    ``n_envs`` mpe2 worlds of one layout: positions, velocities and utterances as arrays.

    :param n_envs: Worlds in the batch.
    :param bodies: The entities' static properties.
    :param n_agents: Agents (their utterances are kept in :attr:`comm`).
    :param dim_c: Size of an utterance.
    """

    def __init__(self, n_envs: int, bodies: Bodies, n_agents: int, dim_c: int) -> None:
        n_entities, n_movable = bodies.n_entities, bodies.movable
        self.n_envs = n_envs
        self.bodies = bodies
        #: float64 ``[n_envs, n_entities, 2]``: positions, as mpe2's ``entity.state.p_pos``.
        self.pos = np.zeros((n_envs, n_entities, DIM_P))
        #: float64 ``[n_envs, n_entities, 2]``: velocities (always 0 for the static entities).
        self.vel = np.zeros((n_envs, n_entities, DIM_P))
        #: float64 ``[n_envs, n_agents, dim_c]``: the agents' utterances, as mpe2's ``agent.state.c``.
        self.comm = np.zeros((n_envs, n_agents, dim_c))
        self._keep = 1 - DAMPING  # mpe2's ``(1 - self.damping)``
        self._mass = bodies.mass[:n_movable, None]
        self._max_speed = bodies.max_speed[:n_movable]
        self._capped = bool(np.isfinite(self._max_speed).any())
        # Contacts: every movable collider (a row) against every collider (a column).
        colliders = np.flatnonzero(bodies.collide)
        rows = colliders[colliders < n_movable]
        self._contacts = len(rows) > 0 and len(colliders) > 1
        if not self._contacts:
            return
        self._rows, self._cols = _span(rows), _span(colliders)
        n_rows, n_cols = len(rows), len(colliders)
        # Contact buffers are component-major with the rows innermost (long inner loops for numpy), and the
        # colliders (the axis the forces are summed over) before the rows, so that the sum is sequential.
        self._dist_min = bodies.size[None, colliders] + bodies.size[rows, None]  # mpe2's size_a + size_b
        self._dist_min = np.ascontiguousarray(self._dist_min.T)  # [n_cols, n_rows]
        # 1 at a row's own column (where the distance is 0), added to the distances so that 0 / 0 is not
        # computed there (the force is 0 anyway: delta is 0); adding 0 elsewhere changes nothing.
        self._own = (colliders[:, None] == rows[None, :]).astype(np.float64)
        # The penetration is symmetric: computed once per unordered pair of colliders (at least one of them
        # movable; the rows are the first colliders), as mpe2 does, then written to both of its entries.
        first, second = np.triu_indices(n_cols, 1)
        first, second = first[first < n_rows], second[first < n_rows]
        mirrored = second < n_rows
        self._pairs = (second, first)  # entry (column ``second``, row ``first``)
        self._mirrors = (first[mirrored], second[mirrored])
        self._mirrored = mirrored
        self._pair_dist_min = self._dist_min[second, first]
        self._delta = np.empty((DIM_P, n_envs, n_cols, n_rows))
        self._dist = np.empty((n_envs, n_cols, n_rows))
        self._work = np.empty((n_envs, n_cols, n_rows))
        self._penetration = np.zeros((n_envs, n_cols, n_rows))  # stays 0 in a row's own column
        # Slot 0: the action force; then each collider's contact force, in mpe2's order of addition.
        self._forces = np.zeros((DIM_P, n_envs, 1 + n_cols, n_rows))

    def reset_envs(self, envs: np.ndarray | slice) -> None:
        """
        Zero the velocities and utterances of some worlds (their positions are the scenario's draws).

        :param envs: Which worlds.
        """
        self.vel[envs] = 0.0
        self.comm[envs] = 0.0

    def _contact_forces(self, action_force: np.ndarray) -> np.ndarray:
        """
        mpe2's ``apply_environment_force`` on top of the action forces.

        For each pair of colliders mpe2 adds ``contact_force * delta / dist * penetration`` (with
        ``penetration = logaddexp(0, -(dist - dist_min) / k) * k``) to the first and its negative to
        the second, pairs in order; so entity ``i`` receives its action force plus the forces from the
        colliders ``j = 0, 1, ..`` in increasing ``j``, which is the order of the sum below.

        :param action_force: ``[n_envs, n_movable, 2]``.
        :return: The total force on each movable entity, ``[n_envs, n_movable, 2]``.
        """
        pos, delta, dist, work, forces = self.pos, self._delta, self._dist, self._work, self._forces
        penetration = self._penetration
        rows, cols = self._rows, self._cols
        for axis in range(DIM_P):  # delta[:, b, j, r] = pos[b, row r] - pos[b, collider j]
            np.subtract(pos[:, None, rows, axis], pos[:, cols, None, axis], out=delta[axis])
        np.square(delta[0], out=dist)
        np.square(delta[1], out=work)
        dist += work
        np.sqrt(dist, out=dist)
        dist += self._own
        pair = self._pair_dist_min - dist[:, self._pairs[0], self._pairs[1]]  # exactly mpe2's -(dist - dist_min)
        pair /= CONTACT_MARGIN
        np.logaddexp(0.0, pair, out=pair)
        pair *= CONTACT_MARGIN
        penetration[:, self._pairs[0], self._pairs[1]] = pair
        penetration[:, self._mirrors[0], self._mirrors[1]] = pair[:, self._mirrored]
        contact = forces[:, :, 1:]
        np.multiply(CONTACT_FORCE, delta, out=contact)
        contact /= dist
        contact *= penetration
        forces[:, :, 0] = action_force[:, rows].transpose(2, 0, 1)
        total = action_force.copy()
        # A sequential sum over the slots (not numpy's pairwise one: the rows are the inner loop).
        total[:, rows] = forces.sum(axis=2).transpose(1, 2, 0)
        return total

    def step(self, action_force: np.ndarray) -> None:
        """
        Advance every world one mpe2 step (``apply_environment_force`` and ``integrate_state``).

        :param action_force: ``[n_envs, n_movable, 2]``: each movable entity's action force, as mpe2's
            ``p_force`` after ``apply_action_force`` (the agent's ``action.u``).
        """
        force = self._contact_forces(action_force) if self._contacts else action_force
        n_movable = self.bodies.movable
        pos, vel = self.pos[:, :n_movable], self.vel[:, :n_movable]
        pos += vel * DT
        new_vel = vel * self._keep
        new_vel += (force / self._mass) * DT
        if self._capped:
            speed = np.sqrt(np.square(new_vel[..., 0]) + np.square(new_vel[..., 1]))
            over = speed > self._max_speed
            if over.any():
                cap = np.broadcast_to(self._max_speed, over.shape)[over]
                new_vel[over] = new_vel[over] / speed[over][:, None] * cap[:, None]
        vel[...] = new_vel
