"""
Level-Based Foraging: ``lbf-[Ks-]SxS-Np-Ff[-coop]`` is lbforaging 2.x's ``Foraging-[Ks-]SxS-Np-Ff[-coop]-v3``.

N agents of level 1..2 on an S x S grid load F food items; an item is loaded when the agents next to it that
choose ``LOAD`` reach its level together (``-coop``: every item needs all of them), and each loader's reward is
its share of the item, normalised so a fully loaded field sums to 1 over the agents. ``Ks-`` limits each agent's
sight to K cells (lbforaging registers ``2s``; other K are the same env with that sight). Actions: none, north,
south, west, east, load; lbforaging's valid-action lists are the masks. An episode ends when every item is
loaded (terminated) or after ``episode_limit`` steps (truncated; lbforaging's 50 by default).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import lbforaging  # noqa: F401  (registers the Foraging-* envs)
import numpy as np
from lbforaging.foraging.environment import Action, ForagingEnv

from sb3_ctx.envs.family import TaskFamily, TaskSpec, pattern_parser
from sb3_ctx.envs.gymnasium_task import GymnasiumTask

ID_FORMAT = "lbf-[Ks-]SxS-Np-Ff[-coop] (S in 5..19, N in 2..9, F in 1..4, K in 1..S)"
# What lbforaging 2.0 registers.
SIZES, PLAYERS, FOODS = range(5, 20), range(2, 10), range(1, 5)
EPISODE_LIMIT = 50
#: The action indices by name (lbforaging's ``Action`` order).
LBF_ACTIONS: dict[str, int] = {action.name.lower(): action.value for action in Action}


def _params(groups: dict[str, str | None]) -> dict[str, Any]:
    size, players, food = int(groups["size"]), int(groups["players"]), int(groups["food"])  # type: ignore[arg-type]
    sight = size if groups["sight"] is None else int(groups["sight"])
    if size not in SIZES or players not in PLAYERS or food not in FOODS or not 1 <= sight <= size:
        raise ValueError(
            f"lbf id with S={size}, N={players}, F={food}, K={sight} is out of range; expected {ID_FORMAT}"
        )
    return {"size": size, "players": players, "food": food, "sight": sight, "coop": groups["coop"] is not None}


def upstream_id(params: dict[str, Any]) -> str:
    """:return: lbforaging's id of the full-sight env of these params, e.g. ``"Foraging-8x8-2p-2f-coop-v3"``."""
    coop = "-coop" if params["coop"] else ""
    return f"Foraging-{params['size']}x{params['size']}-{params['players']}p-{params['food']}f{coop}-v3"


def valid_actions(env: ForagingEnv) -> np.ndarray:
    """:return: int8 ``[n_agents, 6]``: lbforaging's valid actions of each player (``NONE`` always is)."""
    valid = env._valid_actions  # lbforaging's own record, refreshed on every reset and step
    return np.array([[action in valid[player] for action in Action] for player in env.players], dtype=np.int8)


def all_loaded(env: ForagingEnv) -> bool:
    """:return: Whether no food is left on the field (lbforaging's episode end other than the step limit)."""
    return int(env.field.sum()) == 0


def build(spec: TaskSpec, settings: dict[str, Any]) -> GymnasiumTask:
    """
    :param spec: A parsed ``lbf-*`` id.
    :param settings: ``episode_limit``, ``reward``, ``render_mode``.
    :return: The task over a new :class:`ForagingEnv`.
    """
    kwargs = {**gym.spec(upstream_id(spec.params)).kwargs, "sight": spec.params["sight"]}
    env = ForagingEnv(**{**kwargs, "max_episode_steps": settings["episode_limit"]})
    return GymnasiumTask(
        spec.task_id,
        env,
        settings["episode_limit"],
        settings["reward"],
        solved=all_loaded,
        avail=valid_actions,
        render_mode=settings["render_mode"],
    )


PATTERN = (
    r"lbf-(?:(?P<sight>[1-9][0-9]*)s-)?(?P<size>[1-9][0-9]*)x(?P=size)"
    r"-(?P<players>[1-9][0-9]*)p-(?P<food>[1-9][0-9]*)f(?P<coop>-coop)?"
)
FAMILY = TaskFamily(
    "lbf", ID_FORMAT, pattern_parser(PATTERN, ID_FORMAT, _params), build, defaults={"episode_limit": EPISODE_LIMIT}
)
