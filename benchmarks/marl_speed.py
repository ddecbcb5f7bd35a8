"""
Training throughput of the multi-agent learners: env steps per second *including learning*.

The default table compares the two ``env_backend`` values side by side: plain QMIX and IQL on spread-3 with
1, 8 and 32 envs, on the ``mpe2`` backend (a loop over mpe2 envs) and the ``vector`` one (numpy, all envs at
once), with the ratio vector / mpe2. ``--prompting`` gives the older table instead: plain against prompted
(tree) IQL and QMIX on spread-3 and spread-10 with 1 and 8 envs (on ``--backend``).

Each measurement runs in its own subprocess (one torch thread), so its peak memory (max RSS) is its own; the
configurations are interleaved repeat by repeat, so that a change of load on a shared machine reaches every
one alike. Reported: the median over ``--repeats`` of wall-clock steps/s and of steps per CPU second (the
process's own CPU time, which other load does not inflate), and the load average before and after.

    python benchmarks/marl_speed.py [--steps 1000] [--repeats 3]      # ~7 min at load 3.6 on 2 cores
    python benchmarks/marl_speed.py --prompting [--steps 6000] [--backend mpe2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

from machine_load import load_average  # a sibling module: this folder is on sys.path when run as a script

BACKENDS = ("mpe2", "vector")
BACKEND_CONFIGS = [
    (algo, "spread-3", n_envs, "none", backend)
    for algo in ("qmix", "iql")
    for n_envs in (1, 8, 32)
    for backend in BACKENDS
]

CHILD = """
import json, resource, sys, time
import torch
torch.set_num_threads(1)
from marl import IQL, QMIX
algo, task, n_envs, prompt, backend = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5]
steps, warmup = int(sys.argv[6]), int(sys.argv[7])
kwargs = {} if prompt == "none" else {"prompt": prompt, "prompt_config": {"warmup_episodes": 40}}
model = {"iql": IQL, "qmix": QMIX}[algo](task, seed=0, n_envs=n_envs, env_backend=backend, **kwargs)
model.learn(warmup)  # fills the buffer past batch_size episodes (and builds the tree, fits the predictor)
start, cpu_start = time.perf_counter(), time.process_time()
model.learn(steps, reset_num_timesteps=False)
seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu_start
print(json.dumps({
    "fps": steps / seconds,
    "cpu_fps": steps / cpu_seconds,
    "updates": model.learner.n_updates,
    "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
}))
"""

#: spread-10's env alone steps about 10x slower than spread-3's (mpe2's O(N^2) Python physics).
STEP_FRACTION = {"spread-3": 1.0, "spread-10": 0.25}
#: Backend table: env steps per env that every timed run plays at least (32 envs need some whole episodes).
MIN_STEPS_PER_ENV = 150
#: Backend table: a warm-up of at least the 32 episodes of a batch (x 25 steps) before the first gradient step.
MIN_WARMUP = 1000


def timed_steps(task: str, n_envs: int, steps: int, minimums: bool = True) -> int:
    """:return: The timed env steps of one run (``minimums``: the backend table's, else the prompting table's)."""
    timed = int(steps * STEP_FRACTION[task])
    return max(timed, MIN_STEPS_PER_ENV * n_envs) if minimums else timed


def measure(
    algo: str, task: str, n_envs: int, prompt: str, backend: str, steps: int, minimums: bool = True
) -> dict[str, float]:
    """Run one configuration in a fresh interpreter and read its figures (warm-up: a quarter of the timed steps)."""
    steps = timed_steps(task, n_envs, steps, minimums)
    warmup = max(steps // 4, MIN_WARMUP) if minimums else steps // 4
    command = [sys.executable, "-c", CHILD, algo, task, str(n_envs), prompt, backend, str(steps), str(warmup)]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    output = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
    return json.loads(output.stdout.strip().splitlines()[-1])


def run_all(
    configs: list[tuple[str, str, int, str, str]], steps: int, repeats: int, minimums: bool = True
) -> dict[tuple[str, str, int, str, str], dict[str, float]]:
    """:return: The median figures of every configuration, measured repeat by repeat (interleaved)."""
    runs: dict[tuple[str, str, int, str, str], list[dict[str, float]]] = {config: [] for config in configs}
    for repeat in range(repeats):
        for config in configs:
            runs[config].append(measure(*config, steps, minimums))
            print(f"repeat {repeat + 1}/{repeats} {config}: {runs[config][-1]}", file=sys.stderr, flush=True)
    return {
        config: {key: statistics.median(run[key] for run in done) for key in done[0]} for config, done in runs.items()
    }


def backend_table(steps: int, repeats: int) -> list[str]:
    """:return: The markdown lines of the vector / mpe2 table."""
    results = run_all(BACKEND_CONFIGS, steps, repeats)
    lines = [
        "| task | algo | n_envs | timed steps | mpe2 steps/s | vector steps/s | vector / mpe2 | mpe2 steps/CPU s "
        "| vector steps/CPU s | vector / mpe2 (CPU) | peak MB mpe2 | peak MB vector |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for algo, task, n_envs, prompt, backend in BACKEND_CONFIGS:
        if backend != "mpe2":
            continue
        mpe2, vector = results[(algo, task, n_envs, prompt, "mpe2")], results[(algo, task, n_envs, prompt, "vector")]
        lines.append(
            f"| {task} | {algo.upper()} | {n_envs} | {timed_steps(task, n_envs, steps)} | {mpe2['fps']:.0f} | "
            f"{vector['fps']:.0f} | {vector['fps'] / mpe2['fps']:.2f}x | {mpe2['cpu_fps']:.0f} | "
            f"{vector['cpu_fps']:.0f} | {vector['cpu_fps'] / mpe2['cpu_fps']:.2f}x | {mpe2['max_rss_mb']:.0f} | "
            f"{vector['max_rss_mb']:.0f} |"
        )
    return lines


def prompting_table(steps: int, repeats: int, backend: str) -> list[str]:
    """:return: The markdown lines of the plain / tree table (the one this benchmark printed first)."""
    configs = [
        (algo, task, n_envs, prompt, backend)
        for task in ("spread-3", "spread-10")
        for n_envs in (1, 8)
        for algo in ("iql", "qmix")
        for prompt in ("none", "tree")
    ]
    results = run_all(configs, steps, repeats, minimums=False)
    lines = [
        "| task | n_envs | algo | timed steps | plain steps/s | tree steps/s | overhead (plain/tree) | peak MB plain "
        "| peak MB tree |",
        "| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for algo, task, n_envs, prompt, _ in configs:
        if prompt != "none":
            continue
        plain, tree = results[(algo, task, n_envs, "none", backend)], results[(algo, task, n_envs, "tree", backend)]
        lines.append(
            f"| {task} | {n_envs} | {algo.upper()} | {timed_steps(task, n_envs, steps, False)} | {plain['fps']:.0f} | "
            f"{tree['fps']:.0f} | {plain['fps'] / tree['fps']:.2f}x | {plain['max_rss_mb']:.0f} | "
            f"{tree['max_rss_mb']:.0f} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--steps",
        type=int,
        help=f"timed env steps per run, at least {MIN_STEPS_PER_ENV} per env (default: 1000; --prompting 6000)",
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--prompting", action="store_true", help="plain against prompted (tree) instead")
    parser.add_argument("--backend", choices=BACKENDS, default="mpe2", help="env_backend of --prompting")
    args = parser.parse_args()
    before = load_average()
    if args.prompting:
        lines = prompting_table(args.steps or 6000, args.repeats, args.backend)
    else:
        lines = backend_table(args.steps or 1000, args.repeats)
    print("\n".join(lines))
    print(f"\nmedian of {args.repeats}; before: {before}; after: {load_average()}")


if __name__ == "__main__":
    main()
