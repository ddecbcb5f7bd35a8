"""
The task suite: MPE's spread-N (and its -fixed / -sparse variants), tag-N, reference-N; Level-Based Foraging
(lbf-...) and the warehouse (rware-...).

``make_task("spread-3")`` gives a :class:`MultiAgentTask`; the single-agent tasks (``spread-1``,
``tag-1``) are also gymnasium envs, registered when this package is imported. A new family is a
:class:`TaskFamily` given to :func:`register_family` (and, for a batched implementation, a builder given to
:func:`register_batched_builder`).
"""

from sb3_ctx.envs.family import TaskFamily, TaskSpec, pattern_parser
from sb3_ctx.envs.gym_env import SINGLE_AGENT_TASKS, SingleAgentTaskEnv, register_gym_envs
from sb3_ctx.envs.smax import register_smax
from sb3_ctx.envs.suite import FAMILIES, make_task, parse_task_id, register_family
from sb3_ctx.envs.task import MultiAgentTask
from sb3_ctx.envs.vector import make_vec_task, register_batched_builder

register_gym_envs()
register_smax()  # smax-MAP (JaxMARL's SMAX; jax is imported when such a task is built)

__all__ = [
    "FAMILIES",
    "SINGLE_AGENT_TASKS",
    "MultiAgentTask",
    "SingleAgentTaskEnv",
    "TaskFamily",
    "TaskSpec",
    "make_task",
    "make_vec_task",
    "parse_task_id",
    "pattern_parser",
    "register_batched_builder",
    "register_family",
    "register_gym_envs",
]
