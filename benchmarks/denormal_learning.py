"""
Does flushing subnormal floats to zero (``marl train --flush-denormals``) change what QMIX learns? Pairs of runs
that differ only in the flag (same task, method, seed and settings: the ``scaling`` profile's vector backend,
8 envs, 200 updates between target updates, 20 greedy evaluation episodes every 20k steps), side by side:
where their evaluations first differ, and their final, best and mean-over-the-curve returns.

Flushing changes some roundings, so a pair is not bit-identical; from the first difference on, the two runs
are as far apart as two seeds can be. The question is whether the differences lean one way. Runs whose folder
already has its evaluations are not run again.

    python benchmarks/denormal_learning.py --out results/denormals [--steps 200000]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

#: (task, prompt, seed) of each pair.
PAIRS = [("spread-5", "none", 0), ("spread-5", "tree", 0)] + [("spread-10", "none", seed) for seed in (10, 11, 12)]
MODES = ("no-flush-denormals", "flush-denormals")
SETTINGS = ["n_envs:8", "env_backend:vector", "target_update_interval:1600"]


def run_folder(out: Path, task: str, prompt: str, seed: int, mode: str) -> Path:
    """:return: The ``-f`` root of one run of a pair."""
    return out / f"{task}-{prompt}-seed{seed}-{mode}"


def evaluation_curve(root: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """:return: Evaluation steps and mean returns of the run under ``root``, ``None`` before it has any."""
    files = sorted(root.glob("*/*/evaluations.npz"))
    if not files:
        return None
    with np.load(files[0]) as data:
        return data["timesteps"], data["results"].mean(axis=1)


def train(root: Path, task: str, prompt: str, seed: int, mode: str, steps: int) -> None:
    """Run one ``marl train`` of a pair (one torch thread), its output in ``<root>.log``."""
    command = [sys.executable, "-m", "marl", "train", "--algo", "qmix", "--env", task, "--prompt", prompt]
    command += ["--seed", str(seed), "-n", str(steps), "-f", str(root), "--eval-freq", "20000"]
    command += ["--eval-episodes", "20", "--save-freq", "0", "--params", *SETTINGS, "--num-threads", "1", f"--{mode}"]
    with root.with_suffix(".log").open("w") as log:
        subprocess.run(command, stdout=log, stderr=subprocess.STDOUT, check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="folder of the runs")
    parser.add_argument("--steps", type=int, default=200000, help="env steps per run")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    print("| task | method | seed | first differing evaluation | final (kept / flushed) | best | mean over curve |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: |")
    differences: dict[str, list[float]] = {"final": [], "best": [], "mean": []}
    for task, prompt, seed in PAIRS:
        curves = []
        for mode in MODES:
            root = run_folder(args.out, task, prompt, seed, mode)
            if evaluation_curve(root) is None:
                train(root, task, prompt, seed, mode, args.steps)
            curves.append(evaluation_curve(root))
        (steps, kept), (_, flushed) = curves
        first = next((f"{int(t) // 1000}k" for t, a, b in zip(steps, kept, flushed) if a != b), "none")
        figures = {"final": (kept[-1], flushed[-1]), "best": (kept.max(), flushed.max())}
        figures["mean"] = (kept.mean(), flushed.mean())
        for name, (a, b) in figures.items():
            differences[name].append(float(b - a))
        cells = " | ".join(f"{a:.1f} / {b:.1f}" for a, b in figures.values())
        print(f"| {task} | QMIX{'+tree' if prompt == 'tree' else ''} | {seed} | {first} | {cells} |")
    print("\nflushed - kept, per pair, then mean ± std over the pairs:")
    for name, values in differences.items():
        listed = ", ".join(f"{value:+.1f}" for value in values)
        print(f"- {name}: {listed}; {statistics.mean(values):+.1f} ± {statistics.stdev(values):.1f}")


if __name__ == "__main__":
    main()
