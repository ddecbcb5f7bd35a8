"""The task suite: parse ``"<family>-<N>"`` ids, validate overrides and build the :class:`MultiAgentTask`."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pettingzoo import ParallelEnv

from sb3_ctx.envs import reference, tag
from sb3_ctx.envs.mpe_versions import simple_reference, simple_spread
from sb3_ctx.envs.task import REWARD_REDUCTIONS, MultiAgentTask

EPISODE_LIMIT = 25
RENDER_MODES = ("rgb_array", None)
# Overrides every family takes, with their defaults.
COMMON_DEFAULTS: dict[str, Any] = {"episode_limit": EPISODE_LIMIT, "reward": "sum", "render_mode": "rgb_array"}


@dataclass(frozen=True)
class TaskFamily:
    """
    One family of tasks: its range of N, its own overrides and how to build its parallel env.

    :param name: The id prefix, e.g. ``"spread"``.
    :param n_min: Smallest N.
    :param n_max: Largest N.
    :param defaults: The family's own overrides with their defaults.
    :param build: ``build(n, max_cycles=..., render_mode=..., **family_overrides) -> ParallelEnv``.
    """

    name: str
    n_min: int
    n_max: int
    defaults: dict[str, Any]
    build: Callable[..., ParallelEnv]

    @property
    def id_format(self) -> str:
        """:return: e.g. ``"spread-N (N in 1..64)"``."""
        return f"{self.name}-N (N in {self.n_min}..{self.n_max})"


def _build_spread(n: int, **kwargs: Any) -> ParallelEnv:
    return simple_spread.parallel_env(N=n, **kwargs)


def _build_tag(n: int, **kwargs: Any) -> ParallelEnv:
    return tag.parallel_env(num_predators=n, **kwargs)


def _build_reference(n: int, **kwargs: Any) -> ParallelEnv:
    # reference-2 is mpe2's simple_reference as shipped; larger N is the paper's variant.
    return simple_reference.parallel_env(**kwargs) if n == 2 else reference.parallel_env(N=n, **kwargs)


FAMILIES: dict[str, TaskFamily] = {
    family.name: family
    for family in (
        TaskFamily("spread", 1, 64, {"local_ratio": 0.5}, _build_spread),
        TaskFamily("tag", 1, 16, {"prey_policy": "heuristic"}, _build_tag),
        TaskFamily("reference", 2, 16, {"local_ratio": 0.5}, _build_reference),
    )
}

_N_PATTERN = re.compile(r"[1-9][0-9]*")


def _valid_ids() -> str:
    return ", ".join(family.id_format for family in FAMILIES.values())


def parse_task_id(task_id: str) -> tuple[TaskFamily, int]:
    """
    Split a task id into its family and N.

    :param task_id: ``"<family>-<N>"``, e.g. ``"spread-3"``.
    :return: The family and N.
    :raises ValueError: Unknown family, missing or malformed N, or N out of the family's range.
    """
    if not isinstance(task_id, str):
        raise TypeError(f"task id must be a str like 'spread-3', got {type(task_id).__name__}; valid: {_valid_ids()}")
    name, _, n_text = task_id.partition("-")
    if name not in FAMILIES:
        raise ValueError(f"unknown task family {name!r} in task id {task_id!r}; valid: {_valid_ids()}")
    family = FAMILIES[name]
    if not n_text:
        raise ValueError(f"task id {task_id!r} has no N; expected {family.id_format}; valid: {_valid_ids()}")
    if not _N_PATTERN.fullmatch(n_text):
        raise ValueError(
            f"task id {task_id!r}: N must be a positive integer, got {n_text!r}; expected {family.id_format}; "
            f"valid: {_valid_ids()}"
        )
    n = int(n_text)
    if not family.n_min <= n <= family.n_max:
        raise ValueError(f"task id {task_id!r}: N={n} is out of range; expected {family.id_format}")
    return family, n


def _check_overrides(family: TaskFamily, overrides: dict[str, Any]) -> dict[str, Any]:
    """Merge ``overrides`` into the family's defaults, rejecting unknown keys and bad values."""
    settings = {**COMMON_DEFAULTS, **family.defaults}
    unknown = sorted(set(overrides) - set(settings))
    if unknown:
        raise ValueError(f"unknown override(s) {unknown} for {family.name}-N; valid overrides: {sorted(settings)}")
    settings.update(overrides)
    limit = settings["episode_limit"]
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise ValueError(f"episode_limit must be a positive int, got {limit!r}")
    if settings["reward"] not in REWARD_REDUCTIONS:
        raise ValueError(f"reward must be one of {REWARD_REDUCTIONS}, got {settings['reward']!r}")
    if settings["render_mode"] not in RENDER_MODES:
        raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {settings['render_mode']!r}")
    if "local_ratio" in settings:
        ratio = settings["local_ratio"]
        if isinstance(ratio, bool) or not isinstance(ratio, (int, float)) or not 0.0 <= ratio <= 1.0:
            raise ValueError(f"local_ratio must be a number in [0, 1], got {ratio!r}")
    if "prey_policy" in settings and settings["prey_policy"] not in tag.PREY_POLICIES:
        raise ValueError(f"prey_policy must be one of {sorted(tag.PREY_POLICIES)}, got {settings['prey_policy']!r}")
    return settings


def make_task(task_id: str, **overrides: Any) -> MultiAgentTask:
    """
    Build a task of the suite.

    Ids: ``spread-N`` (simple_spread, N agents and landmarks, N in 1..64), ``tag-N`` (N predators
    against one heuristic prey, 2 obstacles, N in 1..16), ``reference-N`` (N in 2..16; 2 is
    simple_reference as shipped, more is the paper's variant). Overrides: ``episode_limit`` (25),
    ``reward`` (``"sum"`` or ``"mean"``), ``render_mode`` (``"rgb_array"`` or ``None``), and per family
    ``local_ratio`` (spread, reference; 0.5) or ``prey_policy`` (tag; ``"heuristic"`` or ``"random"``).

    :param task_id: e.g. ``"spread-3"``.
    :param overrides: Settings that differ from the defaults above.
    :return: The task.
    :raises ValueError: A malformed id, an N out of range, an unknown override or a bad override value.
    """
    family, n = parse_task_id(task_id)
    settings = _check_overrides(family, overrides)
    episode_limit = settings.pop("episode_limit")
    reward = settings.pop("reward")
    parallel_env = family.build(n, max_cycles=episode_limit, **settings)
    return MultiAgentTask(task_id, parallel_env, episode_limit=episode_limit, reward=reward)
