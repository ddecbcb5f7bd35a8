"""
Epsilon-greedy action selection with the prompting hooks, one for DRQN and the multi-agent controller alike.

The random numbers come from an :class:`ExplorationDraws` that each learner supplies, so each keeps its own
stream (and a seeded run draws the same numbers as before the two shared this function).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from sb3_ctx.common.action_masks import nth_available


class ExplorationDraws(Protocol):
    """Where to explore and which random actions to take there."""

    def explores(self, shape: tuple[int, ...], epsilon: float) -> np.ndarray:
        """
        :param shape: Shape of the actions.
        :param epsilon: Exploration rate in ``[0, 1]``.
        :return: Booleans of that shape: where a random action replaces the chosen one.
        """
        ...

    def random_actions(self, shape: tuple[int, ...]) -> np.ndarray:
        """
        Asked only after :meth:`explores`, and only when some action explores.

        :param shape: Shape of the actions.
        :return: Uniformly random actions of that shape.
        """
        ...


class GlobalDraws:
    """
    numpy's global stream (the one SB3 seeds): a coin per action on every call, the random actions only when one
    of them explores.

    :param n_actions: Discrete actions.
    :param start: The first action (a ``Discrete`` space's ``start``).
    """

    def __init__(self, n_actions: int, start: int = 0) -> None:
        self.n_actions = n_actions
        self.start = start

    def explores(self, shape: tuple[int, ...], epsilon: float) -> np.ndarray:
        return np.random.rand(*shape) < epsilon

    def random_actions(self, shape: tuple[int, ...]) -> np.ndarray:
        return self.start + np.random.randint(self.n_actions, size=shape)


class GeneratorDraws:
    """
    A generator's stream: one draw of ``[2, *shape]`` numbers serves the coins and the random actions (nothing is
    drawn at ``epsilon = 0``); with masks, a random action is uniform among the available ones.

    :param rng: The generator.
    :param n_actions: Discrete actions.
    :param avail: Optional bool ``[*shape, n_actions]`` masks, at least one True per action's row.
    """

    def __init__(self, rng: np.random.Generator, n_actions: int, avail: np.ndarray | None = None) -> None:
        self.rng = rng
        self.n_actions = n_actions
        self.avail = avail
        self._pick: np.ndarray | None = None

    def explores(self, shape: tuple[int, ...], epsilon: float) -> np.ndarray:
        if epsilon <= 0.0:
            return np.zeros(shape, dtype=bool)
        coin, self._pick = self.rng.random((2, *shape))
        return coin < epsilon

    def random_actions(self, shape: tuple[int, ...]) -> np.ndarray:
        assert self._pick is not None and self._pick.shape == shape, "random_actions comes after explores"
        if self.avail is None:
            return (self._pick * self.n_actions).astype(np.int64)
        return nth_available(self.avail, self._pick)


def epsilon_greedy(
    greedy: np.ndarray,
    epsilon: float,
    draws: ExplorationDraws,
    greedy_actions: np.ndarray | None = None,
    exploration_actions: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """
    Each action is a random one with probability ``epsilon``, else the greedy one.

    :param greedy: The greedy actions.
    :param epsilon: Exploration rate in ``[0, 1]``.
    :param draws: Where to explore and the random actions.
    :param greedy_actions: Optional actions of the same shape that replace the greedy one where they are ``>= 0``
        (the predictor's, ``prompt_style="greedy"``); exploration still applies on top.
    :param exploration_actions: Optional actions that an exploring action takes instead of the random one where
        they are ``>= 0`` (the predictor's, ``prompt_style="explore"``); the same random numbers are drawn.
    :return: The actions, and booleans of their shape: where the action is a hook's (a greedy hook's where the
        action did not explore, an exploration hook's where it did), not where another choice happens to equal it.
    """
    actions = greedy if greedy_actions is None else np.where(greedy_actions >= 0, greedy_actions, greedy)
    explores = draws.explores(actions.shape, epsilon)
    guided = np.zeros(actions.shape, dtype=bool) if greedy_actions is None else (greedy_actions >= 0) & ~explores
    if not explores.any():
        return actions, guided
    random_actions = draws.random_actions(actions.shape)
    if exploration_actions is not None:
        explored_guide = explores & (exploration_actions >= 0)
        random_actions = np.where(explored_guide, exploration_actions, random_actions)
        guided = guided | explored_guide
    return np.where(explores, random_actions, actions), guided
