"""
DRQN vs PromptedDRQN (tree) vs PromptedDRQN (pool) on ``spread-1``, with the hyperparameters of
``zoo_configs/drqn.yml`` (one entry for both; ``prompt_config`` is used by the prompted runs only).

Every ``--eval-freq`` steps the greedy utility policy is evaluated on a separate env with its own seeds
(``--eval-episodes`` episodes, the predictor never acts). Prints, per method: the mean ± std over seeds of
the final return, the steps until the seed-mean return first gets 90 % of the way from the random
policy's return to plain DRQN's final return,
wall-clock seconds per 1k steps and the overhead ratio prompted/plain; saves a learning-curve PNG.

    python benchmarks/drqn_spread1.py [--steps 20000] [--seeds 0 1 2] [--jobs 2] [--out docs/drqn_spread1.png]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
METHODS = ("drqn", "tree", "pool")
TASK = "spread-1"


def hyperparameters(method: str) -> dict:
    """The zoo entry for spread-1 of DRQN (plain) or PromptedDRQN (tree / pool)."""
    from sb3_ctx.common.zoo_config import read_yaml, resolve_hyperparameters
    from sb3_ctx.drqn.prompted_drqn import PromptedDRQN

    params, _ = resolve_hyperparameters(read_yaml(REPO / "zoo_configs/drqn.yml"), TASK, PromptedDRQN)
    if method == "drqn":
        params.pop("prompt_config", None)
    else:
        params["prompt"] = method
    return params


def run(method: str, seed: int, steps: int, eval_freq: int, eval_episodes: int) -> dict:
    """Train one seed of one method in a single ``learn`` call, evaluating every ``eval_freq`` steps."""
    import torch

    torch.set_num_threads(1)
    import gymnasium as gym
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from sb3_ctx.drqn import DRQN  # importing sb3_ctx registers spread-1
    from sb3_ctx.drqn.prompted_drqn import PromptedDRQN

    class Evaluate(BaseCallback):
        """Greedy evaluation on a separate env; its time is kept out of the training wall-clock."""

        def __init__(self) -> None:
            super().__init__()
            self.env = Monitor(gym.make(TASK))
            self.env.reset(seed=10_000 + seed)
            self.curve: list[tuple[int, float]] = []
            self.ratios: list[float] = []
            self.eval_seconds = 0.0

        def _on_step(self) -> bool:
            if self.num_timesteps % eval_freq == 0:
                start = time.perf_counter()
                mean_return, _ = evaluate_policy(self.model, self.env, n_eval_episodes=eval_episodes)
                self.eval_seconds += time.perf_counter() - start
                self.curve.append((self.num_timesteps, float(mean_return)))
                self.ratios.append(float(self.logger.name_to_value.get("prompt/ratio", 0.0)))
            return True

    params = hyperparameters(method)
    params.pop("policy", None)
    model = (DRQN if method == "drqn" else PromptedDRQN)(TASK, seed=seed, device="cpu", **params)
    evaluation = Evaluate()
    start = time.perf_counter()
    model.learn(steps, callback=evaluation)
    seconds = time.perf_counter() - start - evaluation.eval_seconds
    return {"method": method, "seed": seed, "curve": evaluation.curve, "ratios": evaluation.ratios, "seconds": seconds}


def random_policy_return(episodes: int = 100) -> float:
    """Mean return of a uniformly random policy on spread-1."""
    from sb3_ctx.envs.demo import random_task_returns

    return float(random_task_returns(TASK, episodes, seed=20_000).mean())


def steps_to_reach(curve: np.ndarray, steps: np.ndarray, target: float) -> int | None:
    """First step at which the curve reaches ``target`` (returns are negative: higher is better)."""
    hit = np.flatnonzero(curve >= target)
    return int(steps[hit[0]]) if len(hit) else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--eval-freq", type=int, default=2_000)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", default="docs/drqn_spread1.png")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    jobs = [(m, s, args.steps, args.eval_freq, args.eval_episodes) for m in METHODS for s in args.seeds]
    wall = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(run, *zip(*jobs)))
    wall = time.perf_counter() - wall
    by_method = {m: [r for r in results if r["method"] == m] for m in METHODS}
    steps = np.array([t for t, _ in by_method["drqn"][0]["curve"]])
    curves = {m: np.array([[v for _, v in r["curve"]] for r in rs]) for m, rs in by_method.items()}
    seconds = {m: np.median([r["seconds"] for r in rs]) / (args.steps / 1000) for m, rs in by_method.items()}
    # 90 % of the way from the random policy's return to plain DRQN's final return (issue 6's definition).
    random_return, plain_final = random_policy_return(), curves["drqn"].mean(axis=0)[-1]
    target = random_return + 0.9 * (plain_final - random_return)
    print(f"spread-1, {len(args.seeds)} seeds, {args.steps} steps, eval every {args.eval_freq} steps")
    print(f"threshold: random {random_return:.1f} -> plain DRQN final {plain_final:.1f}; 90 % of the way: {target:.1f}")
    print("| method | final return | steps to threshold | s / 1k steps | overhead vs DRQN | prompted-step ratio |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for method in METHODS:
        final = curves[method][:, -1]
        reached = steps_to_reach(curves[method].mean(axis=0), steps, target)
        ratio = np.mean([r["ratios"][-1] for r in by_method[method]])
        name = "DRQN" if method == "drqn" else f"PromptedDRQN ({method})"
        print(
            f"| {name} | {final.mean():.1f} ± {final.std():.1f} | "
            f"{reached if reached is not None else 'not reached'} | {seconds[method]:.2f} | "
            f"{seconds[method] / seconds['drqn']:.2f}x | {ratio:.2f} |"
        )
    print(f"total wall-clock: {wall:.0f} s with {args.jobs} jobs")
    plot(steps, curves, args.out)
    Path(args.out).with_suffix(".json").write_text(json.dumps(results, indent=1))


def plot(steps: np.ndarray, curves: dict[str, np.ndarray], out: str) -> None:
    """Mean ± std across seeds of the greedy evaluation return."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for method, values in curves.items():
        mean, std = values.mean(axis=0), values.std(axis=0)
        label = "DRQN" if method == "drqn" else f"PromptedDRQN ({method})"
        ax.plot(steps, mean, label=label)
        ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("env steps")
    ax.set_ylabel("greedy evaluation return")
    ax.set_title("spread-1: DRQN vs PromptedDRQN (mean ± std over seeds)")
    ax.legend()
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)


if __name__ == "__main__":
    main()
