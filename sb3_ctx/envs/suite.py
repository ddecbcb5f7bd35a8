"""
The task suite: one registry of task families, each with its own id grammar and builder.

``parse_task_id`` finds the family by the id's prefix (the text before the first ``-``) and lets it parse the
rest; ``make_task`` validates the overrides and builds the :class:`MultiAgentTask`. A new family is a
:class:`~sb3_ctx.envs.family.TaskFamily` passed to :func:`register_family`.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from pettingzoo import ParallelEnv

from sb3_ctx.envs import lbf, reference, rware, spread_variants, tag
from sb3_ctx.envs.family import TaskFamily, TaskSpec
from sb3_ctx.envs.mpe_versions import simple_reference, simple_spread
from sb3_ctx.envs.task import REWARD_REDUCTIONS, MultiAgentTask

EPISODE_LIMIT = 25
RENDER_MODES = ("rgb_array", None)
# Overrides every family takes, with their defaults (a family may change the defaults).
COMMON_DEFAULTS: dict[str, Any] = {"episode_limit": EPISODE_LIMIT, "reward": "sum", "render_mode": "rgb_array"}

_N_PATTERN = re.compile(r"[1-9][0-9]*")
# What may follow ``spread-N``: ``-fixed``, ``-fixed-K``, ``-sparse`` or a fixed one then ``-sparse``.
_SPREAD_TAIL = re.compile(r"(?P<n>[^-]*)(?P<fixed>-fixed(?:-(?P<k>(?!sparse)[^-]*))?)?(?P<sparse>-sparse)?")
# Largest K of spread-N-fixed-K.
MAX_FIXED_STARTS = 10_000


def mpe_parser(name: str, n_min: int, n_max: int, variants: bool = False) -> Callable[[str], dict[str, Any]]:
    """
    The parser of ``<name>-N`` ids (and, with ``variants``, spread's ``-fixed[-K]`` and ``-sparse``).

    :param name: The family's prefix.
    :param n_min: Smallest N.
    :param n_max: Largest N.
    :param variants: Accept spread's variants.
    :return: ``parse(task_id) -> {"n": N, "fixed": K or None, "sparse": bool}``.
    """
    id_format = f"{name}-N (N in {n_min}..{n_max})"

    def parse(task_id: str) -> dict[str, Any]:
        tail = task_id.partition("-")[2]
        match = _SPREAD_TAIL.fullmatch(tail) if variants else None
        n_text = tail if match is None else match["n"]
        if not n_text:
            raise ValueError(f"task id {task_id!r} has no N; expected {id_format}")
        if match is None and "-" in tail and _N_PATTERN.fullmatch(tail.partition("-")[0]):
            kinds = "-fixed[-K] and -sparse" if variants else "none"
            raise ValueError(f"task id {task_id!r}: unknown variant (those of {name}-N: {kinds}); expected {id_format}")
        if not _N_PATTERN.fullmatch(n_text):
            raise ValueError(f"task id {task_id!r}: N must be a positive integer, got {n_text!r}; expected {id_format}")
        n = int(n_text)
        if not n_min <= n <= n_max:
            raise ValueError(f"task id {task_id!r}: N={n} is out of range; expected {id_format}")
        fixed = None
        if match is not None and match["fixed"]:
            k_text = match["k"]
            fixed = spread_variants.DEFAULT_FIXED_STARTS if k_text is None else k_text
            if k_text is not None and (not _N_PATTERN.fullmatch(k_text) or int(k_text) > MAX_FIXED_STARTS):
                raise ValueError(f"task id {task_id!r}: K must be an integer in 1..{MAX_FIXED_STARTS}, got {k_text!r}")
        return {"n": n, "fixed": None if fixed is None else int(fixed), "sparse": bool(match and match["sparse"])}

    return parse


def _mpe_builder(make_env: Callable[..., ParallelEnv]) -> Callable[[TaskSpec, dict[str, Any]], MultiAgentTask]:
    """:return: A family builder that wraps ``make_env(params, max_cycles=..., **family overrides)``."""

    def build(spec: TaskSpec, settings: dict[str, Any]) -> MultiAgentTask:
        own = {key: value for key, value in settings.items() if key not in ("episode_limit", "reward")}
        parallel_env = make_env(spec.params, max_cycles=settings["episode_limit"], **own)
        return MultiAgentTask(spec.task_id, parallel_env, settings["episode_limit"], settings["reward"])

    return build


def _spread_env(params: dict[str, Any], **kwargs: Any) -> ParallelEnv:
    if params["fixed"] is None and not params["sparse"]:
        return simple_spread.parallel_env(N=params["n"], **kwargs)
    return spread_variants.parallel_env(N=params["n"], n_starts=params["fixed"], sparse=params["sparse"], **kwargs)


def _tag_env(params: dict[str, Any], **kwargs: Any) -> ParallelEnv:
    return tag.parallel_env(num_predators=params["n"], **kwargs)


def _reference_env(params: dict[str, Any], **kwargs: Any) -> ParallelEnv:
    # reference-2 is mpe2's simple_reference as shipped; larger N is the paper's variant.
    n = params["n"]
    return simple_reference.parallel_env(**kwargs) if n == 2 else reference.parallel_env(N=n, **kwargs)


def _check_mpe(spec: TaskSpec, settings: dict[str, Any]) -> None:
    if "local_ratio" in settings:
        ratio = settings["local_ratio"]
        if isinstance(ratio, bool) or not isinstance(ratio, (int, float)) or not 0.0 <= ratio <= 1.0:
            raise ValueError(f"local_ratio must be a number in [0, 1], got {ratio!r}")
    if "prey_policy" in settings and settings["prey_policy"] not in tag.PREY_POLICIES:
        raise ValueError(f"prey_policy must be one of {sorted(tag.PREY_POLICIES)}, got {settings['prey_policy']!r}")


def _spread_variant_defaults(params: dict[str, Any]) -> dict[str, Any]:
    # -sparse rewards every agent with the shared covering signal: the mean counts it once.
    return {"reward": "mean"} if params["sparse"] else {}


FAMILIES: dict[str, TaskFamily] = {}


def register_family(family: TaskFamily) -> None:
    """
    Add a family to the suite (``make_task``, ``make_vec_task`` and every id check then know it).

    :param family: The family; its :attr:`~TaskFamily.name` must be new.
    :raises ValueError: A family of that name is already registered.
    """
    if family.name in FAMILIES:
        raise ValueError(f"task family {family.name!r} is already registered")
    FAMILIES[family.name] = family


for _family in (
    TaskFamily(
        "spread",
        "spread-N (N in 1..64), spread-N-fixed[-K], spread-N-sparse, spread-N-fixed[-K]-sparse",
        mpe_parser("spread", 1, 64, variants=True),
        _mpe_builder(_spread_env),
        {"local_ratio": 0.5},
        _check_mpe,
        _spread_variant_defaults,
    ),
    TaskFamily(
        "tag",
        "tag-N (N in 1..16)",
        mpe_parser("tag", 1, 16),
        _mpe_builder(_tag_env),
        {"prey_policy": "heuristic"},
        _check_mpe,
    ),
    TaskFamily(
        "reference",
        "reference-N (N in 2..16)",
        mpe_parser("reference", 2, 16),
        _mpe_builder(_reference_env),
        {"local_ratio": 0.5},
        _check_mpe,
    ),
    lbf.FAMILY,
    rware.FAMILY,
):
    register_family(_family)


def _valid_ids() -> str:
    return ", ".join(family.id_format for family in FAMILIES.values())


def parse_task_id(task_id: str) -> TaskSpec:
    """
    Find a task id's family and let it parse the id.

    :param task_id: e.g. ``"spread-3"``, ``"spread-3-fixed"``, ``"lbf-8x8-2p-2f-coop"``, ``"rware-tiny-2ag"``.
    :return: The parsed id.
    :raises ValueError: An unknown family or an id its family does not take (naming every valid format).
    """
    if not isinstance(task_id, str):
        raise TypeError(f"task id must be a str like 'spread-3', got {type(task_id).__name__}; valid: {_valid_ids()}")
    name = task_id.partition("-")[0]
    if name not in FAMILIES:
        raise ValueError(f"unknown task family {name!r} in task id {task_id!r}; valid: {_valid_ids()}")
    family = FAMILIES[name]
    try:
        params = family.parse(task_id)
    except ValueError as error:
        raise ValueError(f"{error}; valid: {_valid_ids()}") from None
    return TaskSpec(task_id, family, params)


def _check_overrides(spec: TaskSpec, overrides: dict[str, Any]) -> dict[str, Any]:
    """Merge ``overrides`` into the family's defaults, rejecting unknown keys and bad values."""
    family = spec.family
    settings = {**COMMON_DEFAULTS, **family.defaults, **family.variant_defaults(spec.params)}
    unknown = sorted(set(overrides) - set(settings))
    if unknown:
        raise ValueError(f"unknown override(s) {unknown} for {family.name}; valid overrides: {sorted(settings)}")
    settings.update(overrides)
    limit = settings["episode_limit"]
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise ValueError(f"episode_limit must be a positive int, got {limit!r}")
    if settings["reward"] not in REWARD_REDUCTIONS:
        raise ValueError(f"reward must be one of {REWARD_REDUCTIONS}, got {settings['reward']!r}")
    if settings["render_mode"] not in RENDER_MODES:
        raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {settings['render_mode']!r}")
    family.check(spec, settings)
    return settings


def make_task(task_id: str, **overrides: Any) -> MultiAgentTask:
    """
    Build a task of the suite.

    Ids (docs/tasks.md has the table): ``spread-N`` (simple_spread, N agents and landmarks, N in 1..64) with
    the variants ``spread-N-fixed[-K]`` (K fixed starts, 4 by default) and ``spread-N-sparse`` (reward 1 on
    covered steps); ``tag-N`` (N predators against one heuristic prey, 2 obstacles, N in 1..16);
    ``reference-N`` (N in 2..16; 2 is simple_reference as shipped, more is the paper's variant);
    ``lbf-[Ks-]SxS-Np-Ff[-coop]`` (lbforaging's Level-Based Foraging, with action masks);
    ``rware-{tiny|small|medium|large}-Nag[-easy|-hard]`` (rware's warehouse). Overrides: ``episode_limit``
    (25; lbf 50, rware 500), ``reward`` (``"sum"`` or ``"mean"``; ``-sparse`` defaults to the mean),
    ``render_mode`` (``"rgb_array"`` or ``None``), and per family ``local_ratio`` (spread, reference; 0.5;
    unused by ``-sparse``) or ``prey_policy`` (tag; ``"heuristic"`` or ``"random"``).

    :param task_id: e.g. ``"spread-3"``.
    :param overrides: Settings that differ from the defaults above.
    :return: The task.
    :raises ValueError: A malformed id, an N out of range, an unknown override or a bad override value.
    """
    spec = parse_task_id(task_id)
    return spec.family.build(spec, _check_overrides(spec, overrides))
