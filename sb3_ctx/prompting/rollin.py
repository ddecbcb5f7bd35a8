"""
What ends the predictor's control of a prompted episode (``PromptConfig.rollin``): the paper's switch, or a
hand-over step ``h`` as in Jump-Start RL (Uchendu et al. 2022), where the guide policy rolls in for the first
``h`` steps and the learner plays the rest.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from typing import Any, ClassVar

import numpy as np

from sb3_ctx.prompting.config import PromptConfig


class RollIn(ABC):
    """
    One rule for the hand-over step of each prompted episode.

    :param config: The prompting settings (``rollin_*``).
    :param episode_limit: ``T``, the longest episode.
    :param seed: Seed of the draws.
    """

    #: The ``rollin`` name.
    name: ClassVar[str]

    def __init__(self, config: PromptConfig, episode_limit: int, seed: int | None = None) -> None:
        self.config = config
        self.episode_limit = episode_limit

    @abstractmethod
    def handover(self, n_episodes: int) -> np.ndarray | None:
        """
        :param n_episodes: Episodes starting now.
        :return: Their hand-over steps ``[n_episodes]`` (the predictor chooses the steps ``t < h``), or ``None``
            when the switch decides.
        """

    def record_evaluation(self, mean_return: float) -> None:  # noqa: B027 (only the curriculum listens)
        """Take note of a greedy evaluation's mean return."""

    def state_dict(self) -> dict[str, Any]:
        """What a checkpoint keeps (nothing by default)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:  # noqa: B027 (only the curriculum has state)
        """Inverse of :meth:`state_dict`."""


class SwitchRollIn(RollIn):
    """The paper's: the predictor keeps control until its predicted observation departs (Eq. 12)."""

    name = "switch"

    def handover(self, n_episodes: int) -> None:
        return None


class RandomRollIn(RollIn):
    """JSRL-Random: ``h`` uniform on ``0 .. T``, drawn for each episode."""

    name = "random"

    def __init__(self, config: PromptConfig, episode_limit: int, seed: int | None = None) -> None:
        super().__init__(config, episode_limit, seed)
        # Its own stream, so that the prompter's other draws do not change with it.
        self._rng = np.random.default_rng(None if seed is None else [seed, 2])

    def handover(self, n_episodes: int) -> np.ndarray:
        return self._rng.integers(0, self.episode_limit + 1, size=n_episodes)


class CurriculumRollIn(RollIn):
    """
    JSRL's curriculum: ``h`` starts at ``T``; when the moving average of the last ``rollin_window`` greedy
    evaluations reaches ``rollin_threshold``, ``h`` drops by ``rollin_decrement`` (not below 0) and the average
    starts over.
    """

    name = "curriculum"

    def __init__(self, config: PromptConfig, episode_limit: int, seed: int | None = None) -> None:
        super().__init__(config, episode_limit, seed)
        self.h = episode_limit
        self._evaluations: deque[float] = deque(maxlen=config.rollin_window)

    def handover(self, n_episodes: int) -> np.ndarray:
        return np.full(n_episodes, self.h, dtype=np.int64)

    def record_evaluation(self, mean_return: float) -> None:
        self._evaluations.append(float(mean_return))
        threshold = self.config.rollin_threshold
        full = len(self._evaluations) == self._evaluations.maxlen
        if full and threshold is not None and np.mean(self._evaluations) >= threshold and self.h > 0:
            self.h = max(0, self.h - self.config.rollin_decrement)
            self._evaluations.clear()

    def state_dict(self) -> dict[str, Any]:
        return {"h": self.h, "evaluations": list(self._evaluations)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.h = int(state["h"])
        self._evaluations.clear()
        self._evaluations.extend(state["evaluations"])


#: Every roll-in rule by its ``rollin`` name.
ROLLIN_CLASSES: dict[str, type[RollIn]] = {rule.name: rule for rule in (SwitchRollIn, RandomRollIn, CurriculumRollIn)}
