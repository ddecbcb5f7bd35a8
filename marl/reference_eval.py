"""
The reference policies a learner is judged against: uniformly random actions (the lower reference) and the
task family's hand-written heuristic (the upper reference, :mod:`sb3_ctx.envs.heuristics`), as ``marl eval
--policy`` prints them and as the reports draw them. Both play the episodes that the reports' random baseline
plays: episode ``b`` is the task reset with ``seed + b``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from marl.callbacks import EVAL_SEED_OFFSET
from sb3_ctx.envs.heuristics import HEURISTICS, evaluate_heuristic, random_task_returns
from sb3_ctx.envs.suite import parse_task_id


def heuristic_returns(task_id: str, episodes: int, seed: int = EVAL_SEED_OFFSET) -> np.ndarray:
    """:return: Team returns of the task family's heuristic, ``[episodes]`` (seeded ``seed, seed + 1, ...``)."""
    return evaluate_heuristic(task_id, episodes, seed).returns


def random_returns(task_id: str, episodes: int, seed: int = EVAL_SEED_OFFSET) -> np.ndarray:
    """:return: Team returns of uniformly random (available) actions, ``[episodes]`` (seeded as above)."""
    return random_task_returns(task_id, episodes, seed)


#: ``marl eval --policy`` choices: name to the function that plays its episodes.
REFERENCE_POLICIES: dict[str, Callable[[str, int, int], np.ndarray]] = {
    "heuristic": heuristic_returns,
    "random": random_returns,
}


def has_heuristic(task_id: str) -> bool:
    """:return: Whether the task's family has a heuristic policy."""
    return parse_task_id(task_id).family.name in HEURISTICS


def check_eval_form(folder: str | None, policy: str | None, task_id: str | None, render: str | None) -> None:
    """
    Check that ``marl eval`` was given one of its two forms: a run folder, or ``--policy`` with ``--env``.

    :param folder: The run folder argument.
    :param policy: ``--policy``.
    :param task_id: ``--env``.
    :param render: ``--render`` (a run's GIF).
    :raises ValueError: Another combination, naming the valid forms.
    """
    choices = "|".join(REFERENCE_POLICIES)
    if policy is not None and (folder is not None or render is not None):
        raise ValueError(f"--policy {policy} evaluates a reference policy on --env; drop the run folder and --render")
    if policy is None and (folder is None or task_id is not None):
        raise ValueError(f"marl eval takes a run folder (the run's task) or --policy {{{choices}}} --env TASK")
    if render is not None and Path(render).suffix.lower() != ".gif":
        raise ValueError(f"--render writes a GIF; give a file name ending in .gif, got {render!r}")


def evaluate_reference(policy: str, task_id: str | None, episodes: int, seed: int | None = None) -> str:
    """
    Play a reference policy and describe its return (what ``marl eval --policy`` prints).

    :param policy: A key of :data:`REFERENCE_POLICIES`.
    :param task_id: The task, e.g. ``"spread-10"``.
    :param episodes: Episodes to play.
    :param seed: Seed of the first episode (default: the seed the reports' reference returns use).
    :return: One line: mean ± std return over the episodes.
    :raises ValueError: An unknown policy, no task, or a task whose family has no heuristic.
    """
    if policy not in REFERENCE_POLICIES:
        raise ValueError(f"unknown policy {policy!r}; valid: {', '.join(REFERENCE_POLICIES)}")
    if task_id is None:
        raise ValueError(f"--policy {policy} needs --env TASK (e.g. --env spread-10)")
    if policy == "heuristic" and not has_heuristic(task_id):
        family = parse_task_id(task_id).family.name
        raise ValueError(
            f"{task_id}: the {family} family has no heuristic policy; families with one: {', '.join(HEURISTICS)}"
        )
    seed = EVAL_SEED_OFFSET if seed is None else seed
    returns = REFERENCE_POLICIES[policy](task_id, episodes, seed)
    return (
        f"{policy} policy on {task_id}: return {returns.mean():.2f} ± {returns.std():.2f} over {len(returns)} "
        f"episodes (seeds {seed}..{seed + len(returns) - 1})"
    )
