"""
Joint env steps per CPU second with random actions, for the task families beyond plain MPE (docs/tasks.md).

``python benchmarks/task_speed.py`` prints one markdown table: for each task and batch size B (1, 8, 64),
:func:`~sb3_ctx.envs.make_vec_task` (auto-resetting, with the action masks read every step where the task has
them, as the runner does) against B upstream envs stepped in a Python loop (lbforaging's and rware's own
``gym.make`` envs; for spread's variants mpe2's simple_spread, the env they change). A step of B envs counts B.
Both sides get the same pre-drawn uniform actions; the time is process CPU time, the two sides alternate runs
and the best of ``--repeats`` is kept, so other load on a shared machine falls on both alike.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from sb3_ctx.envs import lbf, make_vec_task, parse_task_id, rware
from sb3_ctx.envs.mpe_versions import simple_spread

TASKS = ("lbf-8x8-2p-2f-coop", "lbf-2s-10x10-3p-3f", "rware-tiny-2ag", "spread-3-fixed", "spread-3-sparse")
N_ENVS = (1, 8, 64)


def _upstream_step_fn(task_id: str, n_envs: int) -> tuple[Callable[[np.ndarray], None], int, int]:
    """:return: ``step(actions [n_envs, n_agents])`` over ``n_envs`` upstream envs (resetting), n_agents, n_actions."""
    spec = parse_task_id(task_id)
    if spec.family.name in ("lbf", "rware"):
        module = lbf if spec.family.name == "lbf" else rware
        envs = [gym.make(module.upstream_id(spec.params)).unwrapped for _ in range(n_envs)]
        for b, env in enumerate(envs):
            env.reset(seed=b)
        n_agents, n_actions = len(envs[0].action_space), int(envs[0].action_space[0].n)

        def step(actions: np.ndarray) -> None:
            for env, joint in zip(envs, actions.tolist()):
                if env.step(joint)[2]:
                    env.reset()

        return step, n_agents, n_actions
    parallel = [simple_spread.parallel_env(N=spec.params["n"], max_cycles=25) for _ in range(n_envs)]
    for b, env in enumerate(parallel):
        env.reset(seed=b)
    agents = parallel[0].possible_agents

    def step_mpe(actions: np.ndarray) -> None:
        for env, joint in zip(parallel, actions.tolist()):
            _, _, terminated, truncated, _ = env.step(dict(zip(agents, joint)))
            if any(terminated.values()) or any(truncated.values()):
                env.reset()

    return step_mpe, len(agents), 5


def _ours_step_fn(task_id: str, n_envs: int) -> tuple[Callable[[np.ndarray], None], int, int]:
    vec = make_vec_task(task_id, n_envs)
    vec.reset(seed=0)

    def step(actions: np.ndarray) -> None:
        vec.step(actions)
        if vec.has_action_masks:
            vec.avail_actions()

    return step, vec.n_agents, vec.n_actions


def _rate(step: Callable[[np.ndarray], None], actions: np.ndarray) -> float:
    """:return: Joint env steps per CPU second over the pre-drawn ``actions`` ``[steps, n_envs, n_agents]``."""
    start = time.process_time()
    for joint in actions:
        step(joint)
    return actions.shape[0] * actions.shape[1] / max(time.process_time() - start, 1e-9)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--joint-steps", type=int, default=4000, help="env steps per run (a step of B envs counts B)")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"load average {os.getloadavg()[0]:.2f}; best of {args.repeats}, {args.joint_steps} joint steps per run\n")
    print("| task | B | ours (steps/CPU s) | upstream loop (steps/CPU s) | ours / upstream |")
    print("|---|---:|---:|---:|---:|")
    for task_id in args.tasks:
        for n_envs in N_ENVS:
            ours, n_agents, n_actions = _ours_step_fn(task_id, n_envs)
            upstream, _, _ = _upstream_step_fn(task_id, n_envs)
            steps = max(args.joint_steps // n_envs, 10)
            actions = rng.integers(n_actions, size=(steps, n_envs, n_agents))
            best = {"ours": 0.0, "upstream": 0.0}
            for _ in range(args.repeats):
                best["ours"] = max(best["ours"], _rate(ours, actions))
                best["upstream"] = max(best["upstream"], _rate(upstream, actions))
            ratio = best["ours"] / best["upstream"]
            print(f"| {task_id} | {n_envs} | {best['ours']:,.0f} | {best['upstream']:,.0f} | {ratio:.2f} |", flush=True)


if __name__ == "__main__":
    main()
