"""
Prompting's CPU cost per env step against plain, side by side, for one configuration.

The plain run (``--prompt none``) and the prompted one (``--prompt tree`` or ``pool``) of the same algorithm,
task and ``--params`` each run in a fresh interpreter with one torch thread, one at a time, interleaved repeat
by repeat so that a change of load reaches both alike. Each builds its model as ``marl train`` does (the zoo
config's entry for the task, ``--params`` on top; ``--prompt-params`` only on the prompted run), learns
``--warmup`` env steps untimed (the buffer fills, the tree is built and, where it is fit, the predictor), then
``--steps`` timed ones. Reported: the medians over ``--repeats`` of CPU seconds per 1k env steps (the process's
own CPU time, which other load inflates far less than wall-clock) and of wall-clock steps/s, the ratio
prompted / plain of each, and the load average before and after.

    python benchmarks/prompting_overhead.py --algo qmix --env spread-3 --prompt tree \\
        --prompt-params prompt_config.prompt_share:0.0 prompt_config.value_bound:0.1 [--steps 20000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

from machine_load import load_average  # a sibling module: this folder is on sys.path when run as a script

CHILD = """
import json, sys, time
import torch
torch.set_num_threads(1)
from marl.experiment import make_model, parse_params, resolve_run_config
algo, env, prompt, warmup, steps = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
params = parse_params(sys.argv[6:])
config = resolve_run_config(algo, env, prompt=prompt, seed=0, n_timesteps=warmup + steps, params=params)
model = make_model(config)
model.learn(warmup)
start, cpu_start = time.perf_counter(), time.process_time()
model.learn(steps, reset_num_timesteps=False)
seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu_start
print(json.dumps({"cpu_s_per_1k": 1000 * cpu_seconds / steps, "fps": steps / seconds}))
"""


def measure(algo: str, env: str, prompt: str, warmup: int, steps: int, params: list[str]) -> dict[str, float]:
    """:return: The figures of one run in a fresh interpreter (one thread for torch and BLAS)."""
    command = [sys.executable, "-c", CHILD, algo, env, prompt, str(warmup), str(steps), *params]
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    output = subprocess.run(command, capture_output=True, text=True, env=environment)
    if output.returncode != 0:
        raise SystemExit(f"prompting_overhead: {prompt} run failed:\n{output.stderr[-3000:]}")
    return json.loads(output.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    """Measure both runs ``--repeats`` times and print the table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="qmix", help="qmix, vdn or iql (default qmix)")
    parser.add_argument("--env", default="spread-3", help="task id (default spread-3)")
    parser.add_argument("--prompt", default="tree", choices=("tree", "pool"), help="the prompted run's (tree)")
    parser.add_argument("--params", nargs="*", default=[], help="KEY:VALUE overrides for both runs")
    parser.add_argument("--prompt-params", nargs="*", default=[], help="KEY:VALUE overrides for the prompted run")
    parser.add_argument("--warmup", type=int, default=5000, help="untimed env steps first (5000)")
    parser.add_argument("--steps", type=int, default=20000, help="timed env steps (20000)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    before = load_average()
    sides = {"plain": ("none", args.params), "prompted": (args.prompt, [*args.params, *args.prompt_params])}
    runs: dict[str, list[dict[str, float]]] = {side: [] for side in sides}
    for repeat in range(args.repeats):
        for side, (prompt, params) in sides.items():
            runs[side].append(measure(args.algo, args.env, prompt, args.warmup, args.steps, params))
            print(f"repeat {repeat + 1}/{args.repeats} {side}: {runs[side][-1]}", file=sys.stderr, flush=True)
    median = {
        side: {key: statistics.median(run[key] for run in done) for key in done[0]} for side, done in runs.items()
    }
    plain, prompted = median["plain"], median["prompted"]
    print(f"{args.algo.upper()} on {args.env}; {args.warmup} untimed + {args.steps} timed env steps per run")
    print(
        f"both: {' '.join(args.params) or '(the zoo config)'}; prompted: --prompt {args.prompt} "
        f"{' '.join(args.prompt_params)}\n"
    )
    print("| run | CPU s per 1k steps | steps/s (wall) |\n| --- | ---: | ---: |")
    for side in sides:
        print(f"| {side} | {median[side]['cpu_s_per_1k']:.2f} | {median[side]['fps']:.0f} |")
    cpu_ratio, wall_ratio = prompted["cpu_s_per_1k"] / plain["cpu_s_per_1k"], plain["fps"] / prompted["fps"]
    print(f"| prompted / plain | {cpu_ratio:.2f}x | {wall_ratio:.2f}x (time) |")
    print(f"\nmedian of {args.repeats}; before: {before}; after: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
