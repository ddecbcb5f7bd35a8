"""
Exploration-bound variants of simple_spread: ``spread-N-fixed[-K]`` and ``spread-N-sparse`` (and both at once).

``-fixed``: every episode starts from one of ``K`` start configurations (agents' and landmarks' positions), drawn
once from a generator seeded by ``(N, K)`` alone, so they are the same for every env of a task id and the routes
of one episode apply to the next; each reset picks one of them with the env's own generator. ``-sparse``: no
distance shaping and no collision term; every agent is rewarded 1 on a step where every landmark has an agent
within :data:`SPARSE_RADIUS` of it, else 0, and the task's team reward defaults to the mean (1 per covered step).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium.utils import EzPickle
from mpe2._mpe_utils.core import Agent, World
from mpe2._mpe_utils.simple_env import SimpleEnv, make_env
from mpe2.simple_spread.simple_spread import Scenario
from pettingzoo.utils.conversions import parallel_wrapper_fn

#: Start configurations per ``-fixed`` task when the id names no K.
DEFAULT_FIXED_STARTS = 4
#: Covering radius of ``-sparse``: a random policy on spread-3 is rewarded in about 2.6 % of its episodes
#: (docs/tasks.md has the measurement).
SPARSE_RADIUS = 0.3
# simple_spread's colours.
AGENT_COLOR, LANDMARK_COLOR = (0.35, 0.35, 0.85), (0.25, 0.25, 0.25)


def fixed_starts(n_agents: int, n_starts: int) -> np.ndarray:
    """
    The start configurations of ``spread-N-fixed-K``: a function of N and K only.

    :param n_agents: N (agents and landmarks).
    :param n_starts: K.
    :return: float64 ``[K, 2 N, 2]``: agents' positions, then landmarks', each uniform in ``[-1, 1]^2``.
    """
    return np.random.default_rng((n_agents, n_starts)).uniform(-1, +1, (n_starts, 2 * n_agents, 2))


def all_covered(world: World, radius: float) -> bool:
    """:return: Whether every landmark has an agent closer than ``radius``."""
    agents = np.array([agent.state.p_pos for agent in world.agents])
    return all(np.sqrt(np.square(agents - lm.state.p_pos).sum(axis=1)).min() < radius for lm in world.landmarks)


class SpreadVariantScenario(Scenario):
    """
    simple_spread's world and observations, with fixed starts and/or the sparse covering reward.

    :param starts: ``[K, 2 N, 2]`` start configurations (``-fixed``), or ``None`` for simple_spread's random starts.
    :param sparse_radius: Covering radius of the sparse reward, or ``None`` for simple_spread's reward.
    """

    def __init__(self, starts: np.ndarray | None, sparse_radius: float | None) -> None:
        super().__init__()
        self.starts = starts
        self.sparse_radius = sparse_radius

    def reset_world(self, world: World, np_random: np.random.Generator) -> None:
        """simple_spread's reset, then (``-fixed``) one of the start configurations, drawn with ``np_random``."""
        if self.starts is None:
            super().reset_world(world, np_random)
            return
        start = self.starts[int(np_random.integers(len(self.starts)))]
        for agent, pos in zip(world.agents, start):
            agent.color = np.array(AGENT_COLOR)
            agent.state.p_pos, agent.state.p_vel, agent.state.c = (
                pos.copy(),
                np.zeros(world.dim_p),
                np.zeros(world.dim_c),
            )
        for landmark, pos in zip(world.landmarks, start[len(world.agents) :]):
            landmark.color = np.array(LANDMARK_COLOR)
            landmark.state.p_pos, landmark.state.p_vel = pos.copy(), np.zeros(world.dim_p)

    def reward(self, agent: Agent, world: World) -> float:
        """:return: 1 if every landmark is covered, else 0 (``-sparse``); simple_spread's otherwise."""
        if self.sparse_radius is None:
            return super().reward(agent, world)
        return float(all_covered(world, self.sparse_radius))


class raw_env(SimpleEnv, EzPickle):  # mpe2's name for the AEC class
    """
    AEC env of :class:`SpreadVariantScenario`; :func:`parallel_env` is its parallel form.

    :param N: Agents and landmarks.
    :param n_starts: K for ``-fixed`` (``None``: random starts).
    :param sparse: The sparse covering reward (then ``local_ratio`` is unused).
    :param local_ratio: simple_spread's weight of the local (collision) reward.
    :param max_cycles: Steps until truncation.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    """

    metadata = {**SimpleEnv.metadata, "name": "spread_variant_v0"}

    def __init__(
        self,
        N: int = 3,
        n_starts: int | None = None,
        sparse: bool = False,
        local_ratio: float = 0.5,
        max_cycles: int = 25,
        render_mode: str | None = None,
    ) -> None:
        EzPickle.__init__(
            self,
            N=N,
            n_starts=n_starts,
            sparse=sparse,
            local_ratio=local_ratio,
            max_cycles=max_cycles,
            render_mode=render_mode,
        )
        starts = None if n_starts is None else fixed_starts(N, n_starts)
        scenario = SpreadVariantScenario(starts, SPARSE_RADIUS if sparse else None)
        SimpleEnv.__init__(
            self,
            scenario=scenario,
            world=scenario.make_world(N),
            max_cycles=max_cycles,
            render_mode=render_mode,
            local_ratio=None if sparse else local_ratio,
        )


env: Callable[..., Any] = make_env(raw_env)
parallel_env: Callable[..., Any] = parallel_wrapper_fn(env)
