"""
What agent scaling costs: plain and prompted QMIX on spread-N for N in {3, 5, 10, 20, 50}, short runs (where
the time goes and the peak memory per N). What each N learns at the paper's budget (Fig. 5a) is the `scaling`
profile: ``marl bench --profile scaling``.

::

    python benchmarks/scaling.py --out results/scaling
    python benchmarks/scaling.py --out /tmp/scaling --agents 3 10 --budget-scale 0.2

Each configuration trains in its own single-threaded process with the zoo config's hyperparameters
(``zoo_configs/qmix.yml``, the ``default`` entry for the N without one), then evaluates the greedy utility
policy once. Measured: wall-clock and CPU seconds per 1k training steps (no evaluation during training), peak
resident memory of the process (``ru_maxrss``, training and final evaluation), tree size, the prompted-step
ratio of the last 100 training episodes and the greedy evaluation return reached within the budget; and where the
training time goes, by timing the functions that do each job (only the outermost timed call counts, so nothing is
counted twice):

- environment: the vec task's ``step`` / ``reset`` (either ``env_backend``; mpe2's ``MultiAgentTask`` inside);
- acting: the controller's forward pass and epsilon-greedy choice (``MultiAgentController.q_values`` /
  ``select_actions``);
- learning: ``QLearner.train`` (one gradient step on a batch of episodes);
- tree: building, inserting, selecting routes and pruning (``ContextualPrompter.build`` / ``insert``,
  ``TrajectoryTree`` / ``TrajectoryPool`` ``select_routes`` / ``prune``) and the buffer-to-trajectory bridge;
- predictor: ``ContextualPredictor.fit`` and acting with the switch (``ContextualPrompter.act`` / ``observe``);
- other: the rest (replay storage, logging, the training loop).

The runs step mpe2 envs (``env_backend: mpe2``, what the committed ``results/scaling`` was measured on) unless
``--params env_backend:vector`` says otherwise. The budgets shrink with N because mpe2's Spread costs O(N^2) per
step (spread-50 steps at about 25 env steps/s on one core): the default sweep takes about 15 minutes on a 2-core
machine. Warm-up is the zoo config's
40 episodes (1000 steps), so every prompted run builds its tree and prompts for at least its last third.
Writes ``scaling.json`` and ``scaling.md`` into ``--out`` and prints the markdown.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from marl.bench.plan import resolved_hyperparameters
from marl.bench.profile import format_param_value
from marl.bench.runner import SINGLE_THREAD_ENV
from marl.callbacks import EVAL_SEED_OFFSET, evaluate
from marl.experiment import parse_param_value
from marl.run_folder import PROMPT_NONE, read_progress

#: Training steps per N at --budget-scale 1 (see the module docstring).
BUDGETS = {3: 10_000, 5: 8_000, 10: 5_000, 20: 3_000, 50: 1_500}
DEFAULT_AGENTS = (3, 5, 10, 20, 50)
DEFAULT_PROMPTS = (PROMPT_NONE, "tree")
#: Under ``--params``: the envs of the committed results/scaling (made before the vector backend existed).
DEFAULT_PARAMS: dict[str, Any] = {"env_backend": "mpe2"}
PARTS = ("env", "acting", "learning", "tree", "predictor")
RESULT_PREFIX = "SCALING_RESULT "
JSON_FILE = "scaling.json"
MARKDOWN_FILE = "scaling.md"


# ---- timing (inside the worker process) ------------------------------------------------------------------


class SectionTimer:
    """
    CPU seconds per part, accumulated by wrappers around the functions that do each part's work (CPU time, not
    wall-clock, so that other load on a shared machine does not move the shares).

    A call made while another timed call runs is counted in the outer one only.
    """

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(PARTS, 0.0)
        self._inside = False
        self._restore: list[tuple[Any, str, Any]] = []

    def wrap(self, owner: Any, name: str, part: str) -> None:
        """
        Time ``owner.name`` (a class method or a module function) as ``part``.

        :param owner: The class or module that holds it.
        :param name: Its attribute name.
        :param part: One of :data:`PARTS`.
        """
        original = getattr(owner, name)

        @functools.wraps(original)
        def timed(*args: Any, **kwargs: Any) -> Any:
            if self._inside:
                return original(*args, **kwargs)
            self._inside = True
            start = time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[part] += time.process_time() - start
                self._inside = False

        self._restore.append((owner, name, original))
        setattr(owner, name, timed)

    def uninstall(self) -> None:
        """Put the original functions back."""
        for owner, name, original in reversed(self._restore):
            setattr(owner, name, original)
        self._restore.clear()


def install_timers() -> SectionTimer:
    """:return: A timer wrapped around every function listed in the module docstring."""
    import sb3_ctx.common.callbacks as mct2_callback
    from marl.controller import MultiAgentController
    from marl.learners import QLearner
    from sb3_ctx.envs.task import MultiAgentTask
    from sb3_ctx.envs.vector import Mpe2VecTask, VectorMPETask
    from sb3_ctx.prompting.pool import TrajectoryPool
    from sb3_ctx.prompting.predictor import ContextualPredictor
    from sb3_ctx.prompting.prompter import ContextualPrompter
    from sb3_ctx.prompting.tree import TrajectoryTree

    timer = SectionTimer()
    targets: list[tuple[Any, str, str]] = [
        (MultiAgentTask, "step", "env"),
        (MultiAgentTask, "reset", "env"),
        (Mpe2VecTask, "step", "env"),
        (Mpe2VecTask, "reset", "env"),
        (VectorMPETask, "step", "env"),
        (VectorMPETask, "reset", "env"),
        (MultiAgentController, "q_values", "acting"),
        (MultiAgentController, "select_actions", "acting"),
        (QLearner, "train", "learning"),
        (ContextualPrompter, "build", "tree"),
        (ContextualPrompter, "insert", "tree"),
        (TrajectoryTree, "select_routes", "tree"),
        (TrajectoryTree, "prune", "tree"),
        (TrajectoryPool, "select_routes", "tree"),
        (TrajectoryPool, "prune", "tree"),
        (ContextualPredictor, "fit", "predictor"),
        (ContextualPrompter, "act", "predictor"),
        (ContextualPrompter, "observe", "predictor"),
    ]
    # The MCT² callback's own references to the bridge functions (it imported them by name).
    targets += [
        (mct2_callback, name, "tree") for name in ("trajectories_at", "top_trajectories", "random_trajectories")
    ]
    for owner, name, part in targets:
        timer.wrap(owner, name, part)
    return timer


def measure(
    n_agents: int, prompt: str, budget: int, eval_episodes: int, seed: int, params: dict[str, Any], folder: Path
):
    """
    Train and evaluate one configuration in this process (the worker's job).

    :param n_agents: N of spread-N.
    :param prompt: ``"none"``, ``"tree"`` or ``"pool"``.
    :param budget: Training env steps.
    :param eval_episodes: Greedy evaluation episodes after training.
    :param seed: Seed.
    :param params: ``--params``-style overrides for both modes.
    :param folder: Where the run's ``progress.csv`` goes.
    :return: The measurements (JSON-able).
    """
    from stable_baselines3.common.logger import configure

    from marl.algorithms import QMIX
    from sb3_ctx.common.callbacks import MCT2Callback

    th.set_num_threads(1)
    task = f"spread-{n_agents}"
    hyperparameters = resolved_hyperparameters("qmix", prompt, task, tuple(params.items()))
    timer = install_timers()
    model = QMIX(task, seed=seed, prompt=None if prompt == PROMPT_NONE else prompt, **hyperparameters)
    folder.mkdir(parents=True, exist_ok=True)
    model.set_logger(configure(str(folder), ["csv"]))
    callbacks = [MCT2Callback()] if model.prompter is not None else []
    start, cpu_start = time.perf_counter(), time.process_time()
    model.learn(budget, callback=callbacks)
    train_s, train_cpu_s = time.perf_counter() - start, time.process_time() - cpu_start
    model.logger.dump(model.num_timesteps)  # the figures recorded since the last periodic dump
    model.logger.close()
    timer.uninstall()
    eval_start = time.perf_counter()
    returns, _ = evaluate(model, n_episodes=eval_episodes, seed=seed + EVAL_SEED_OFFSET)
    progress = read_progress(folder)
    ratio = progress.get("prompt/ratio", np.array([]))
    ratio = ratio[~np.isnan(ratio)]
    parts = {part: timer.seconds[part] for part in PARTS}
    parts["other"] = max(train_cpu_s - sum(parts.values()), 0.0)
    return {
        "n_agents": n_agents,
        "prompt": prompt,
        "budget": model.num_timesteps,
        "train_s": train_s,
        "train_cpu_s": train_cpu_s,
        "s_per_1k": train_s / model.num_timesteps * 1000,
        "cpu_s_per_1k": train_cpu_s / model.num_timesteps * 1000,
        "parts_cpu_s_per_1k": {part: seconds / model.num_timesteps * 1000 for part, seconds in parts.items()},
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,  # Linux: kilobytes
        "tree_nodes": None if model.prompter is None else int(model.prompter.routes.n_nodes),
        "prompt_ratio_last100": float(ratio[-1]) if len(ratio) else None,  # mean of the last 100 episodes
        "eval_return_mean": float(returns.mean()),
        "eval_return_std": float(returns.std()),
        "eval_episodes": eval_episodes,
        "eval_s": time.perf_counter() - eval_start,
    }


# ---- the sweep (parent process) --------------------------------------------------------------------------


def run_config(
    n_agents: int, prompt: str, budget: int, eval_episodes: int, seed: int, params: dict[str, Any], out: Path
) -> dict[str, Any]:
    """
    Measure one configuration in a fresh single-threaded process.

    :return: Its measurements, or ``{"error": ...}`` with the process's last output when it failed.
    """
    job = {"n_agents": n_agents, "prompt": prompt, "budget": budget, "eval_episodes": eval_episodes, "seed": seed}
    job |= {"params": params, "folder": str(out / "raw" / f"spread-{n_agents}_{prompt}")}
    process = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(job)],
        env={**os.environ, **SINGLE_THREAD_ENV},
        capture_output=True,
        text=True,
        check=False,
    )
    for line in process.stdout.splitlines():
        if line.startswith(RESULT_PREFIX):
            return json.loads(line[len(RESULT_PREFIX) :])
    tail = (process.stdout + process.stderr).strip().splitlines()[-5:]
    return {"n_agents": n_agents, "prompt": prompt, "budget": budget, "error": " | ".join(tail)}


def _cell(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"  # noqa: RUF001 (an en dash marks an empty cell)


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """:return: The two tables (cost and outcome, then where the time goes) as markdown."""
    plain = {row["n_agents"]: row for row in rows if row["prompt"] == PROMPT_NONE and "error" not in row}
    lines = [
        "| N | method | steps | s / 1k steps | CPU s / 1k steps | overhead vs plain (CPU) | peak RSS (MB) "
        "| tree nodes | prompted-step ratio (last 100 ep.) | greedy eval return |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        label = "QMIX" if row["prompt"] == PROMPT_NONE else f"QMIX+{row['prompt']}"
        if "error" in row:
            lines.append(f"| {row['n_agents']} | {label} | {row['budget']} | failed: {row['error']} |||||||")
            continue
        base = plain.get(row["n_agents"])
        overhead = None if base is None or row["prompt"] == PROMPT_NONE else row["cpu_s_per_1k"] / base["cpu_s_per_1k"]
        nodes = None if row["tree_nodes"] is None else float(row["tree_nodes"])
        lines.append(
            f"| {row['n_agents']} | {label} | {row['budget']} | {row['s_per_1k']:.2f} | {row['cpu_s_per_1k']:.2f} | "
            f"{'–' if overhead is None else f'{overhead:.2f}x'} | {row['peak_rss_mb']:.0f} | {_cell(nodes, 0)} | "  # noqa: RUF001
            f"{_cell(row['prompt_ratio_last100'], 3)} | {row['eval_return_mean']:.2f} ± {row['eval_return_std']:.2f} "
            f"({row['eval_episodes']} ep) |"
        )
    lines += [
        "",
        "Where the training time goes, CPU seconds per 1k steps (share of the training CPU time):",
        "",
        "| N | method | " + " | ".join([*PARTS, "other"]) + " |",
        "|---|---|" + "---|" * (len(PARTS) + 1),
    ]
    for row in rows:
        if "error" in row:
            continue
        label = "QMIX" if row["prompt"] == PROMPT_NONE else f"QMIX+{row['prompt']}"
        total = row["cpu_s_per_1k"]
        cells = [f"{seconds:.2f} ({seconds / total:.0%})" for seconds in row["parts_cpu_s_per_1k"].values()]
        lines.append(f"| {row['n_agents']} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """:return: The command line parser."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].strip())
    parser.add_argument(
        "--out", default="results/scaling", help="folder for scaling.json, scaling.md and raw/ (progress.csv per run)"
    )
    parser.add_argument("--agents", type=int, nargs="+", default=list(DEFAULT_AGENTS), help="the N of spread-N")
    parser.add_argument("--prompts", nargs="+", default=list(DEFAULT_PROMPTS), choices=[PROMPT_NONE, "tree", "pool"])
    parser.add_argument("--budget-scale", type=float, default=1.0, help=f"multiplies the budgets {BUDGETS}")
    parser.add_argument("--eval-episodes", type=int, default=20, help="greedy evaluation episodes (default: 20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--params",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help=f"overrides for both modes, over {DEFAULT_PARAMS} (e.g. env_backend:vector)",
    )
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    return parser


def budget_for(n_agents: int, scale: float) -> int:
    """:return: The training steps of spread-N: :data:`BUDGETS` (N above 50 as 50) times ``scale``."""
    key = min((n for n in BUDGETS if n >= n_agents), default=max(BUDGETS))
    return max(int(BUDGETS[key] * scale), 1)


def main(argv: list[str] | None = None, echo: Callable[[str], None] = print) -> int:
    """
    Run the sweep (or, with ``--worker``, one configuration of it).

    :param argv: Arguments (``sys.argv[1:]`` when omitted).
    :param echo: Where progress lines go.
    :return: Exit status (1 when a configuration failed).
    """
    args = build_parser().parse_args(argv)
    if args.worker is not None:
        job = json.loads(args.worker)
        folder = Path(job.pop("folder"))
        print(RESULT_PREFIX + json.dumps(measure(**job, folder=folder)))
        return 0
    if any(n < 1 for n in args.agents) or args.budget_scale <= 0 or args.eval_episodes < 1:
        raise SystemExit("scaling: --agents must be >= 1, --budget-scale > 0 and --eval-episodes >= 1")
    params = dict(DEFAULT_PARAMS)
    for item in args.params:
        key, _, text = item.partition(":")
        params[key] = parse_param_value(text)
        format_param_value(params[key])
    for prompt in args.prompts:
        resolved_hyperparameters("qmix", prompt, "spread-3", tuple(params.items()))  # bad overrides fail here
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    sweep_start = time.perf_counter()
    for n_agents in args.agents:
        for prompt in args.prompts:
            budget = budget_for(n_agents, args.budget_scale)
            echo(f"spread-{n_agents} {prompt}: {budget} steps ...")
            row = run_config(n_agents, prompt, budget, args.eval_episodes, args.seed, params, out)
            rows.append(row)
            if "error" in row:
                echo(f"  failed: {row['error']}")
            else:
                echo(f"  {row['s_per_1k']:.2f} s / 1k steps, greedy eval return {row['eval_return_mean']:.2f}")
    total = time.perf_counter() - sweep_start
    data = {"rows": rows, "total_s": total, "budget_scale": args.budget_scale, "params": params, "seed": args.seed}
    (out / JSON_FILE).write_text(json.dumps(data, indent=1) + "\n")
    text = markdown(rows)
    note = (
        f"QMIX on spread-N, seed {args.seed}, one thread per run, zoo_configs/qmix.yml; sweep wall-clock "
        f"{total / 60:.1f} min.\n\n"
    )
    (out / MARKDOWN_FILE).write_text(note + text + "\n")
    echo(note + text)
    return 1 if any("error" in row for row in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
