"""
How the predictor's actions enter a prompted episode (``PromptConfig.prompt_style``): one small object per style,
used alike by the multi-agent runner and PromptedDRQN.

A style gets the prompter, the current observations and the learner's epsilon-greedy selection (a callable that
takes the optional ``exploration_actions`` / ``greedy_actions`` hooks and tells where it took them) and returns the
joint actions with, per agent, whether the action is the predictor's.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import ClassVar, Protocol

import numpy as np

from sb3_ctx.common.action_masks import is_available

#: The learner's epsilon-greedy selection, with the hooks of
#: :meth:`marl.controller.MultiAgentController.select_guided_actions` as keywords: the actions ``[n_envs, n_agents]``
#: and where they are a hook's.
Selection = Callable[..., tuple[np.ndarray, np.ndarray]]


class ActingPrompter(Protocol):
    """What a style reads from the prompter: the predictor's joint actions and where it is in control."""

    def act(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


class PromptStyle(ABC):
    """One way of combining the predictor's actions with the learner's."""

    #: The ``prompt_style`` name.
    name: ClassVar[str]

    @abstractmethod
    def choose(
        self, prompter: ActingPrompter, obs: np.ndarray, select: Selection, avail: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        :param prompter: Gives the predictor's actions ``[n_envs, n_agents]`` and ``in_control`` ``[n_envs]``.
        :param obs: ``[n_envs, n_agents, obs_dim]`` current observations.
        :param select: The learner's epsilon-greedy selection (which honours the task's masks itself).
        :param avail: The task's masks ``[n_envs, n_agents, n_actions]`` (``None``: every action available): a
            predicted action that is unavailable is never executed; that agent keeps the learner's action.
        :return: Actions ``[n_envs, n_agents]`` and booleans ``[n_envs, n_agents]``: where they are the predictor's.
        """


class PrefixStyle(PromptStyle):
    """The paper's: where the predictor is in control, its actions are every agent's."""

    name = "prefix"

    def choose(
        self, prompter: ActingPrompter, obs: np.ndarray, select: Selection, avail: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        actions, _ = select()
        prompted, in_control = prompter.act(obs)
        chosen = np.broadcast_to(in_control[:, None], actions.shape)
        if avail is not None:
            chosen = chosen & is_available(avail, prompted)
        return np.where(chosen, prompted, actions), chosen.copy()


class GuideStyle(PromptStyle):
    """The predictor's actions go into one hook of the epsilon-greedy selection (``-1`` where not in control)."""

    #: The keyword of the selection they fill.
    hook: ClassVar[str]

    def choose(
        self, prompter: ActingPrompter, obs: np.ndarray, select: Selection, avail: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        prompted, in_control = prompter.act(obs)
        guide = np.where(in_control[:, None], prompted, -1)
        return select(**{self.hook: guide})


class ExploreStyle(GuideStyle):
    """Ours: the predictor's action replaces the random action of the agents that explore on this step."""

    name = "explore"
    hook = "exploration_actions"


class GreedyStyle(GuideStyle):
    """Ours: the predictor's action replaces the greedy one; epsilon-greedy exploration still applies on top."""

    name = "greedy"
    hook = "greedy_actions"


#: Every style by its ``prompt_style`` name.
PROMPT_STYLE_CLASSES: dict[str, PromptStyle] = {
    style.name: style for style in (PrefixStyle(), ExploreStyle(), GreedyStyle())
}


def prompt_style(name: str) -> PromptStyle:
    """
    :param name: A ``prompt_style``.
    :return: Its style.
    :raises ValueError: An unknown name, naming the valid ones.
    """
    if name not in PROMPT_STYLE_CLASSES:
        raise ValueError(f"Unknown prompt_style {name!r}; valid styles are {list(PROMPT_STYLE_CLASSES)}")
    return PROMPT_STYLE_CLASSES[name]
