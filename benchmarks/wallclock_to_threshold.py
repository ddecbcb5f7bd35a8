"""
Steps and wall-clock to the spread-3 threshold for plain QMIX with 1, 8, 16 and 32 envs side by side.

More envs per step means fewer gradient steps per env step (one per rollout of ``n_envs`` episodes, as
pymarl's parallel runner); ``gradient_steps`` restores them, and n-step returns (``n_step``) carry a reward
back further per update. Each configuration is trained by ``marl train`` (one thread) for every seed, two
processes at a time. The threshold is 90 % of the way from the random policy (-79.24, the committed results'
figure) to the n_envs 1 mpe2 run's final seed-mean return, or ``--threshold`` when given (-64.7 is that figure
on seeds 0-2, which lets other seeds be judged by the same bar without the slow reference run). Wall-clock to
threshold is the seed-mean elapsed training time (``time/time_elapsed``, interpolated) at the first evaluation
where the seed-mean return reaches it. Evaluation time (20 episodes every 2500 steps) is included.

::

    python benchmarks/wallclock_to_threshold.py --out /tmp/wallclock [--seeds 0 1 2] [-n 50000]
    python benchmarks/wallclock_to_threshold.py --out /tmp/wallclock --threshold -64.7 \
        --configs "n_envs 32, vector, 8 grad steps" --seeds 3 4
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from marl.run_folder import FINAL_MODEL_FILE, read_evaluations, read_progress

RANDOM_RETURN = -79.24  # spread-3, 200 uniform-random episodes (results/quick/random_policy.json)
REFERENCE = "n_envs 1, mpe2"
FAST = {"env_backend": "vector", "gradient_steps": 8}  # the vector backend with 8 gradient steps per rollout
CONFIGS = {  # label: (n_envs, QMIX hyperparameters over the zoo's spread-3 entry)
    REFERENCE: (1, {"env_backend": "mpe2"}),
    "n_envs 8, vector": (8, {"env_backend": "vector"}),
    "n_envs 8, vector, 8 grad steps": (8, FAST),
    "n_envs 32, vector, 8 grad steps": (32, FAST),
    "n_envs 32, vector, 32 grad steps": (32, {**FAST, "gradient_steps": 32}),
    "n_envs 8, vector, 8 grad steps, 3-step returns": (8, {**FAST, "n_step": 3}),
    "n_envs 16, vector, 8 grad steps, 3-step returns": (16, {**FAST, "n_step": 3}),
    "n_envs 32, vector, 8 grad steps, 3-step returns": (32, {**FAST, "n_step": 3}),
    "n_envs 32, vector, 8 grad steps, 5-step returns": (32, {**FAST, "n_step": 5}),
    "n_envs 32, vector, 8 grad steps, 3-step returns, epsilon over 25k": (
        32,
        {**FAST, "n_step": 3, "epsilon_anneal_time": 25_000},
    ),
    "n_envs 32, vector, 8 grad steps, 3-step returns, epsilon over 25k, lr 1e-3": (
        32,
        {**FAST, "n_step": 3, "epsilon_anneal_time": 25_000, "learning_rate": 1e-3},
    ),
    "n_envs 32, vector, 4 grad steps, 3-step returns, epsilon over 25k": (
        32,
        {**FAST, "gradient_steps": 4, "n_step": 3, "epsilon_anneal_time": 25_000},
    ),
}


def train(out: Path, label: str, seed: int, steps: int) -> Path:
    """Train one run (skipped when its folder holds a finished run's model); :return: its folder."""
    n_envs, hyperparameters = CONFIGS[label]
    root = out / label.replace(", ", "_").replace(" ", "-") / f"seed{seed}"
    folders = sorted(root.glob("qmix/spread-3_*"))
    if not (folders and (folders[-1] / FINAL_MODEL_FILE).is_file()):
        params = [f"{key}:{value}" for key, value in hyperparameters.items()]
        command = [sys.executable, "-m", "marl", "train", "--algo", "qmix", "--env", "spread-3", "--seed", str(seed)]
        command += ["-n", str(steps), "--n-envs", str(n_envs), "-f", str(root), "--eval-freq", "2500"]
        command += ["--eval-episodes", "20", "--save-freq", "0", "--num-threads", "1", "--params", *params]
        env = {**os.environ, "OMP_NUM_THREADS": "1"}
        subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL)
        folders = sorted(root.glob("qmix/spread-3_*"))
    return folders[-1]


def logged_at(progress: dict[str, np.ndarray], column: str, timesteps: np.ndarray) -> np.ndarray:
    """:return: A ``progress.csv`` column interpolated at the given env steps (its empty cells skipped)."""
    known = ~np.isnan(progress[column])
    return np.interp(timesteps, progress["time/total_timesteps"][known], progress[column][known])


def curves(folders: list[Path]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:return: Evaluation steps and, at those steps, the seed means of return, elapsed seconds and gradient steps."""
    returns, seconds, updates = [], [], []
    for folder in folders:
        evaluations = read_evaluations(folder)
        progress = read_progress(folder)
        returns.append(evaluations.results.mean(axis=1))
        seconds.append(logged_at(progress, "time/time_elapsed", evaluations.timesteps))
        updates.append(logged_at(progress, "train/n_updates", evaluations.timesteps))
    return evaluations.timesteps, np.mean(returns, axis=0), np.mean(seconds, axis=0), np.mean(updates, axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("-n", "--steps", type=int, default=50_000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--configs", nargs="+", choices=list(CONFIGS), default=list(CONFIGS), metavar="LABEL")
    parser.add_argument("--threshold", type=float, help="a fixed threshold in place of the reference run's")
    args = parser.parse_args()
    if args.threshold is None and REFERENCE not in args.configs:
        parser.error(f"without --threshold the configurations must include the reference {REFERENCE!r}")
    load_before = os.getloadavg()
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
        futures = {
            (label, seed): pool.submit(train, args.out, label, seed, args.steps)
            for label in args.configs
            for seed in args.seeds
        }
        folders = {key: future.result() for key, future in futures.items()}
    results = {label: curves([folders[(label, s)] for s in args.seeds]) for label in args.configs}
    if args.threshold is None:
        _, reference, _, _ = results[REFERENCE]
        threshold = RANDOM_RETURN + 0.9 * (reference[-1] - RANDOM_RETURN)
    else:
        threshold = args.threshold
    print(
        f"plain QMIX, spread-3, seeds {args.seeds}, {args.steps} steps; threshold {threshold:.2f}; "
        f"load {load_before[0]:.1f} before, {os.getloadavg()[0]:.1f} after; {time.perf_counter() - start:.0f} s"
    )
    print(
        "| configuration | steps to threshold | gradient steps to threshold | wall-clock to threshold (s) "
        "| final return | total wall (s) |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for label in args.configs:
        steps, mean, seconds, updates = results[label]
        reached = np.flatnonzero(mean >= threshold)
        if len(reached):
            first = reached[0]
            hit = f"{steps[first] / 1000:g}k | {updates[first]:.0f} | {seconds[first]:.1f}"
        else:
            hit = "not reached | - | -"
        print(f"| {label} | {hit} | {mean[-1]:.1f} | {seconds[-1]:.1f} |")


if __name__ == "__main__":
    main()
