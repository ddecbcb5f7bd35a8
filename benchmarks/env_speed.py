"""
Joint env steps per second with random actions. Run ``python benchmarks/env_speed.py``; prints two markdown tables.

1. The PettingZoo parallel env alone versus through :class:`~sb3_ctx.envs.MultiAgentTask`.
2. The vector backend (:func:`~sb3_ctx.envs.make_vec_task`) with 1, 8 and 64 envs versus the same
   single parallel env: joint env steps per second (a step of ``n`` envs counts ``n``) and the ratio.

For spread-N and reference-2 the parallel env is mpe2's own; for tag-N and reference-N (N > 2) it is
the suite's mpe2 scenario. All get the same kind of pre-drawn actions; the raw loop only builds the
action dict it needs. Each run alternates whole episodes (reset included) between what is compared,
and the time is process CPU time, so that other load on a shared machine falls on all alike; the
load average is printed with the tables.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from machine_load import load_average  # a sibling module: this folder is on sys.path when run as a script

from sb3_ctx.envs import MultiAgentTask, make_task, make_vec_task
from sb3_ctx.envs.vector import VecMultiAgentTask

# (task id, steps per run): spread-50 is ~150x slower per step than spread-3.
DEFAULT_TASKS = (
    ("spread-3", 2000),
    ("spread-10", 2000),
    ("spread-50", 200),
    ("tag-3", 2000),
    ("reference-2", 2000),
    ("reference-5", 2000),
)
# (task id, steps per run of the single mpe2 env) for the vector table: N = 3, 10, 50.
VECTOR_TASKS = (
    ("spread-3", 1000),
    ("spread-10", 500),
    ("spread-50", 100),
    ("tag-3", 1000),
    ("tag-10", 500),
    ("reference-3", 1000),
    ("reference-10", 500),
)
VECTOR_N_ENVS = (1, 8, 64)


def _raw_episode(task: MultiAgentTask, actions: np.ndarray) -> float:
    """One episode on the bare parallel env; return the CPU seconds taken."""
    env, agents = task.parallel_env, task.agents
    start = time.process_time()
    env.reset()
    for joint in actions:
        env.step(dict(zip(agents, joint.tolist())))
    return time.process_time() - start


def _adapter_episode(task: MultiAgentTask, actions: np.ndarray) -> float:
    """One episode through the adapter; return the CPU seconds taken."""
    start = time.process_time()
    task.reset()
    for joint in actions:
        task.step(joint)
    return time.process_time() - start


def _vector_episode(vec: VecMultiAgentTask, actions: np.ndarray) -> float:
    """One episode of every env of the batch (its auto-reset included); return the CPU seconds taken."""
    start = time.process_time()
    for joint in actions:
        vec.step(joint)
    return time.process_time() - start


def measure_vector(
    task_id: str, steps: int, runs: int, n_envs: tuple[int, ...] = VECTOR_N_ENVS, seed: int = 0
) -> tuple[float, dict[int, float], int]:
    """
    Median joint env steps per CPU second of the single mpe2 parallel env and of vector batches.

    :param task_id: A task of the suite.
    :param steps: Joint steps per run of the single env (rounded up to whole episodes); every batch
        makes as many batched steps.
    :param runs: Runs (the median is reported).
    :param n_envs: Batch sizes.
    :param seed: Seeds the actions and the envs.
    :return: ``(mpe2_steps_per_s, {n: vector_steps_per_s}, steps_per_run)``.
    """
    raw_task = make_task(task_id, render_mode=None)
    raw_task.parallel_env.reset(seed=seed)
    batches = {n: make_vec_task(task_id, n) for n in n_envs}
    for batch in batches.values():
        batch.reset(seed=seed)
    limit = raw_task.episode_limit
    n_episodes = -(-steps // limit)
    rng = np.random.default_rng(seed)
    raw_rates: list[float] = []
    vector_rates: dict[int, list[float]] = {n: [] for n in n_envs}
    for _ in range(runs):
        raw_time, vector_time = 0.0, dict.fromkeys(n_envs, 0.0)
        for episode in range(n_episodes):
            actions = {n: rng.integers(raw_task.n_actions, size=(limit, n, raw_task.n_agents)) for n in n_envs}
            # Rotate which goes first, so that none always runs on a warmer cache.
            order = [None, *n_envs]
            order = order[episode % len(order) :] + order[: episode % len(order)]
            for n in order:
                if n is None:
                    raw_time += _raw_episode(
                        raw_task, rng.integers(raw_task.n_actions, size=(limit, raw_task.n_agents))
                    )
                else:
                    vector_time[n] += _vector_episode(batches[n], actions[n])
        raw_rates.append(n_episodes * limit / raw_time)
        for n in n_envs:
            vector_rates[n].append(n * n_episodes * limit / vector_time[n])
    medians = {n: statistics.median(rates) for n, rates in vector_rates.items()}
    return statistics.median(raw_rates), medians, n_episodes * limit


def measure(task_id: str, steps: int, runs: int, seed: int = 0) -> tuple[float, float, int]:
    """
    Median steps per CPU second of the bare parallel env and of the adapter.

    :param task_id: A task of the suite.
    :param steps: Joint steps per run (rounded up to whole episodes).
    :param runs: Runs (the median is reported).
    :param seed: Seeds the actions and the envs.
    :return: ``(raw_steps_per_s, adapter_steps_per_s, steps_per_run)``.
    """
    raw_task, adapter_task = make_task(task_id, render_mode=None), make_task(task_id, render_mode=None)
    raw_task.parallel_env.reset(seed=seed)
    adapter_task.reset(seed=seed)
    limit = raw_task.episode_limit
    n_episodes = -(-steps // limit)
    rng = np.random.default_rng(seed)
    raw_rates, adapter_rates = [], []
    for _ in range(runs):
        actions = rng.integers(raw_task.n_actions, size=(n_episodes, limit, raw_task.n_agents))
        raw_time = adapter_time = 0.0
        for episode in range(n_episodes):
            # Alternate which goes first, so neither always runs on a warmer cache.
            if episode % 2:
                adapter_time += _adapter_episode(adapter_task, actions[episode])
                raw_time += _raw_episode(raw_task, actions[episode])
            else:
                raw_time += _raw_episode(raw_task, actions[episode])
                adapter_time += _adapter_episode(adapter_task, actions[episode])
        raw_rates.append(n_episodes * limit / raw_time)
        adapter_rates.append(n_episodes * limit / adapter_time)
    return statistics.median(raw_rates), statistics.median(adapter_rates), n_episodes * limit


def main(argv: list[str] | None = None) -> None:
    """
    Print the tables.

    :param argv: Command-line arguments (``--runs``, ``--scale`` to multiply the steps per run, ``--tables``).
    """
    parser = argparse.ArgumentParser(description="MPE env speed: parallel env vs MultiAgentTask vs vector backend")
    parser.add_argument("--runs", type=int, default=5, help="runs of each kind; the median is reported")
    parser.add_argument("--scale", type=float, default=1.0, help="multiplies the steps per run")
    parser.add_argument(
        "--tables", choices=("adapter", "vector", "both"), default="both", help="which comparison to run"
    )
    args = parser.parse_args(argv)
    print(f"Joint steps per CPU second, random actions, median of {args.runs} runs; at the start: {load_average()}\n")
    if args.tables in ("adapter", "both"):
        print("| task | steps/run | parallel env (mpe2) | MultiAgentTask | adapter / raw |")
        print("|---|---:|---:|---:|---:|")
        for task_id, steps in DEFAULT_TASKS:
            raw, adapter, n_steps = measure(task_id, max(1, int(steps * args.scale)), args.runs)
            print(f"| {task_id} | {n_steps} | {raw:,.0f} | {adapter:,.0f} | {adapter / raw:.3f} |")
        print()
    if args.tables in ("vector", "both"):
        sizes = " | ".join(f"vector x{n}" for n in VECTOR_N_ENVS)
        ratios = " | ".join(f"x{n} / mpe2" for n in VECTOR_N_ENVS)
        print(f"| task | steps/run | mpe2 env | {sizes} | {ratios} |")
        print("|---|---:|---:|" + "---:|" * (2 * len(VECTOR_N_ENVS)))
        for task_id, steps in VECTOR_TASKS:
            raw, vector, n_steps = measure_vector(task_id, max(1, int(steps * args.scale)), args.runs)
            rates = " | ".join(f"{vector[n]:,.0f}" for n in VECTOR_N_ENVS)
            gains = " | ".join(f"{vector[n] / raw:.1f}" for n in VECTOR_N_ENVS)
            print(f"| {task_id} | {n_steps} | {raw:,.0f} | {rates} | {gains} |")
        print()
    print(f"At the end: {load_average()}")


if __name__ == "__main__":
    main()
