"""
The MPE task suite: spread-N, tag-N, reference-N.

``make_task("spread-3")`` gives a :class:`MultiAgentTask`; the single-agent tasks (``spread-1``,
``tag-1``) are also gymnasium envs, registered when this package is imported.
"""

from sb3_ctx.envs.gym_env import SINGLE_AGENT_TASKS, SingleAgentTaskEnv, register_gym_envs
from sb3_ctx.envs.suite import FAMILIES, make_task, parse_task_id
from sb3_ctx.envs.task import MultiAgentTask
from sb3_ctx.envs.vector import make_vec_task

register_gym_envs()

__all__ = [
    "FAMILIES",
    "SINGLE_AGENT_TASKS",
    "MultiAgentTask",
    "SingleAgentTaskEnv",
    "make_task",
    "make_vec_task",
    "parse_task_id",
    "register_gym_envs",
]
