"""
Batches of suite tasks: ``make_vec_task("spread-3", n_envs=64)``.

The ``"vector"`` backend steps all envs at once with numpy (one implementation of mpe2's physics,
:mod:`~sb3_ctx.envs.vector.physics`, with each family's resets, rewards and observations in
:mod:`~sb3_ctx.envs.vector.families`); the ``"mpe2"`` backend loops over ``make_task`` tasks and is
the reference it is tested against, episode for episode.
"""

from __future__ import annotations

from typing import Any

from sb3_ctx.envs.suite import _check_overrides, parse_task_id
from sb3_ctx.envs.vector.backends import Mpe2VecTask, VectorMPETask
from sb3_ctx.envs.vector.base import VecMultiAgentTask, check_seed
from sb3_ctx.envs.vector.families import build_scenario

BACKENDS = ("vector", "mpe2")


def make_vec_task(task_id: str, n_envs: int, backend: str = "vector", **overrides: Any) -> VecMultiAgentTask:
    """
    Build ``n_envs`` copies of a task of the suite, stepped together and resetting themselves.

    Env ``b`` reset with seed ``s`` plays exactly the episode of ``make_task(task_id, **overrides)``
    reset with seed ``s + b`` (observations, states and rewards, to float rounding, under the same
    actions); after an automatic reset it plays what that task's ``reset()`` (seed ``None``) would.

    :param task_id: e.g. ``"spread-3"``; the ids and overrides of :func:`~sb3_ctx.envs.make_task`.
    :param n_envs: Envs in the batch (a positive int).
    :param backend: ``"vector"`` (numpy, all envs at once; does not render) or ``"mpe2"`` (a loop over
        ``make_task`` tasks; renders).
    :param overrides: As for :func:`~sb3_ctx.envs.make_task` (``render_mode`` only matters for ``"mpe2"``).
    :return: The batch.
    :raises ValueError: A bad id, override, ``n_envs`` or backend (the id and override messages are
        ``make_task``'s).
    """
    family, n_agents = parse_task_id(task_id)
    settings = _check_overrides(family, overrides)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "mpe2":
        return Mpe2VecTask(task_id, n_envs, **overrides)
    episode_limit, reward = settings.pop("episode_limit"), settings.pop("reward")
    settings.pop("render_mode")
    scenario = build_scenario(family.name, n_envs, n_agents, settings)
    return VectorMPETask(task_id, n_envs, scenario, episode_limit, reward)


from sb3_ctx.envs.vector.sb3_vec_env import SingleAgentVecEnv  # noqa: E402 (it builds through make_vec_task)

__all__ = [
    "BACKENDS",
    "Mpe2VecTask",
    "SingleAgentVecEnv",
    "VecMultiAgentTask",
    "VectorMPETask",
    "check_seed",
    "make_vec_task",
]
