"""
Batches of suite tasks: ``make_vec_task("spread-3", n_envs=64)``.

The ``"vector"`` backend steps all envs at once with numpy (one implementation of mpe2's physics,
:mod:`~sb3_ctx.envs.vector.physics`, with each family's resets, rewards and observations in
:mod:`~sb3_ctx.envs.vector.families`); the ``"mpe2"`` backend loops over ``make_task`` tasks and is
the reference it is tested against, episode for episode (and the only backend of the families without a
batched implementation, e.g. lbf and rware).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sb3_ctx.envs.family import TaskSpec
from sb3_ctx.envs.suite import _check_overrides, parse_task_id
from sb3_ctx.envs.vector.backends import Mpe2VecTask, VectorMPETask
from sb3_ctx.envs.vector.base import VecMultiAgentTask, check_seed
from sb3_ctx.envs.vector.families import SCENARIOS

BACKENDS = ("vector", "mpe2")
#: ``builder(spec, settings, n_envs) -> VecMultiAgentTask``: the families that step a batch at once (the
#: ``"vector"`` backend); the others, and every family under ``"mpe2"``, loop over ``make_task`` tasks.
BATCHED_BUILDERS: dict[str, Callable[[TaskSpec, dict[str, Any], int], VecMultiAgentTask]] = {}


def register_batched_builder(
    family: str, builder: Callable[[TaskSpec, dict[str, Any], int], VecMultiAgentTask]
) -> None:
    """
    Give a family of the suite a batched implementation: ``make_vec_task(..., backend="vector")`` then uses it.

    :param family: The family's name, e.g. ``"spread"``.
    :param builder: ``builder(spec, settings, n_envs)``, with the parsed id and the validated overrides.
    :raises ValueError: The family already has one.
    """
    if family in BATCHED_BUILDERS:
        raise ValueError(f"task family {family!r} already has a batched builder")
    BATCHED_BUILDERS[family] = builder


def _numpy_mpe(spec: TaskSpec, settings: dict[str, Any], n_envs: int) -> VectorMPETask:
    """The numpy backend of the MPE families."""
    own = {key: value for key, value in settings.items() if key not in ("episode_limit", "reward", "render_mode")}
    scenario = SCENARIOS[spec.family.name](n_envs, spec.params, own)
    return VectorMPETask(spec.task_id, n_envs, scenario, settings["episode_limit"], settings["reward"])


for _name in SCENARIOS:
    register_batched_builder(_name, _numpy_mpe)


def make_vec_task(task_id: str, n_envs: int, backend: str = "vector", **overrides: Any) -> VecMultiAgentTask:
    """
    Build ``n_envs`` copies of a task of the suite, stepped together and resetting themselves.

    Env ``b`` reset with seed ``s`` plays exactly the episode of ``make_task(task_id, **overrides)``
    reset with seed ``s + b`` (observations, states and rewards, to float rounding, under the same
    actions); after an automatic reset it plays what that task's ``reset()`` (seed ``None``) would.

    :param task_id: e.g. ``"spread-3"``; the ids and overrides of :func:`~sb3_ctx.envs.make_task`.
    :param n_envs: Envs in the batch (a positive int).
    :param backend: ``"vector"`` (the family's batched implementation: numpy for spread, tag and reference;
        a loop over ``make_task`` tasks for a family without one, such as lbf and rware) or ``"mpe2"``
        (always the loop; renders).
    :param overrides: As for :func:`~sb3_ctx.envs.make_task` (``render_mode`` only matters for the loop).
    :return: The batch.
    :raises ValueError: A bad id, override, ``n_envs`` or backend (the id and override messages are
        ``make_task``'s).
    """
    spec = parse_task_id(task_id)
    settings = _check_overrides(spec, overrides)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    builder = BATCHED_BUILDERS.get(spec.family.name)
    if backend == "mpe2" or builder is None:
        return Mpe2VecTask(task_id, n_envs, **overrides)
    return builder(spec, settings, n_envs)


from sb3_ctx.envs.vector.sb3_vec_env import SingleAgentVecEnv  # noqa: E402 (it builds through make_vec_task)

__all__ = [
    "BACKENDS",
    "BATCHED_BUILDERS",
    "Mpe2VecTask",
    "SingleAgentVecEnv",
    "VecMultiAgentTask",
    "VectorMPETask",
    "check_seed",
    "make_vec_task",
    "register_batched_builder",
]
