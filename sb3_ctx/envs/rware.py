"""
Multi-Robot Warehouse: ``rware-{tiny|small|medium|large}-Nag[-easy|-hard]`` is rware 2.x's ``rware-...-v2``.

N robots fetch the requested shelves to the goal cells and bring them back; a robot is rewarded 1 for each
requested shelf it delivers (rware's individual reward), the team reward is the sum. ``-easy`` requests 2 N
shelves at a time, ``-hard`` N / 2, the default N. Actions: none, forward, left, right, toggle load, all always
available. Episodes only end at ``episode_limit`` steps (truncated; 500, epymarl's ``time_limit``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import rware  # noqa: F401  (registers the rware-* envs)
from rware.warehouse import Warehouse

from sb3_ctx.envs.family import TaskFamily, TaskSpec, pattern_parser
from sb3_ctx.envs.gymnasium_task import GymnasiumTask

ID_FORMAT = "rware-{tiny|small|medium|large}-Nag[-easy|-hard] (N in 1..19)"
AGENTS = range(1, 20)  # what rware 2.0 registers
EPISODE_LIMIT = 500


def _params(groups: dict[str, str | None]) -> dict[str, Any]:
    n = int(groups["n"])  # type: ignore[arg-type]
    if n not in AGENTS:
        raise ValueError(f"rware id with N={n} is out of range; expected {ID_FORMAT}")
    return {"size": groups["size"], "n": n, "difficulty": groups["difficulty"] or ""}


def upstream_id(params: dict[str, Any]) -> str:
    """:return: rware's id, e.g. ``"rware-tiny-2ag-v2"``."""
    return f"rware-{params['size']}-{params['n']}ag{params['difficulty']}-v2"


def build(spec: TaskSpec, settings: dict[str, Any]) -> GymnasiumTask:
    """
    :param spec: A parsed ``rware-*`` id.
    :param settings: ``episode_limit``, ``reward``, ``render_mode``.
    :return: The task over a new :class:`Warehouse`.
    """
    env = Warehouse(**{**gym.spec(upstream_id(spec.params)).kwargs, "max_steps": settings["episode_limit"]})
    return GymnasiumTask(
        spec.task_id, env, settings["episode_limit"], settings["reward"], render_mode=settings["render_mode"]
    )


PATTERN = r"rware-(?P<size>tiny|small|medium|large)-(?P<n>[1-9][0-9]*)ag(?P<difficulty>-easy|-hard)?"
FAMILY = TaskFamily(
    "rware", ID_FORMAT, pattern_parser(PATTERN, ID_FORMAT, _params), build, defaults={"episode_limit": EPISODE_LIMIT}
)
