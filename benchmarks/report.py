"""
Turn a results folder of ``benchmarks/reproduce.py`` into ``docs/results.md``, PNG figures and a summary file.

::

    python benchmarks/report.py --results results/quick --out docs/results.md

What it measures (issue 6's honesty rules):

- the **greedy evaluation return** of the utility policy (no predictor, separate eval envs, ``eval_episodes``
  per point) is the only return the tables and the threshold use; mean ± std over seeds;
- **steps-to-threshold**: the first evaluation step at which the seed-mean return reaches 90 % of the way from
  the uniform-random policy's return (measured here, cached in ``random_policy.json``) to the plain learner's
  final return, and the speed-up plain / prompted;
- the **training-episode return** (``rollout/ep_rew_mean``: ε-greedy, predictor-driven steps included) in its
  own, labelled figure and table, never in place of the evaluation;
- wall-clock per 1k steps (``runs.csv``) and the prompting overhead ratio; the prompted-step ratio over
  training (paper Fig. 9), tree size and predictor accuracy, which say why prompting did or did not help.

Besides the markdown and the figures (next to ``--out``), ``<results>/report.json`` holds every aggregated
number and curve, small enough to commit without ``raw/``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from collaborative import COLLABORATIVE_FILE
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from reproduce import (
    SUMMARY_FILE,
    Plan,
    RunSpec,
    find_run_folder,
    format_param_value,
    is_complete,
    load_plan,
    method_key,
    method_label,
    read_run_rows,
)

from marl.callbacks import EVAL_SEED_OFFSET
from marl.plotting import RunCurve, aggregate, group_runs
from marl.run_folder import PROMPT_NONE, TIMESTEPS_COLUMN, read_evaluations, read_progress, read_run_config
from sb3_ctx.envs.demo import random_task_returns

RANDOM_FILE = "random_policy.json"
REPORT_FILE = "report.json"
THRESHOLD_FRACTION = 0.9  # issue 6: 90 % of the way from random to the plain learner's final return
TRAIN_RETURN = "rollout/ep_rew_mean"
PROMPT_RATIO = "prompt/ratio"
PROMPT_ORDER = ("tree", "pool", PROMPT_NONE)  # the paper's column order: (T), (P), plain
MODE_NAMES = {"tree": "tree", "pool": "pool", PROMPT_NONE: "plain"}
PROMPT_COLORS = {"tree": "tab:blue", "pool": "tab:orange", PROMPT_NONE: "tab:gray"}
ALGO_STYLES = ("-", "--", ":", "-.")
#: Markers of the second, third, ... curve of one method whose runs differ in their hyperparameters.
GROUP_MARKERS = (None, "o", "s", "^", "v", "D")
NOT_REACHED = "not reached"
NO_VALUE = "–"  # noqa: RUF001 (an en dash marks an empty cell)
TIMES = "×"  # noqa: RUF001
TITLE_WIDTH = 48  # characters per line of a panel title (a 5-inch panel)


# ---- reading runs ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunData:
    """
    What the report uses from one run.

    :param spec: The planned run.
    :param eval_curve: Mean greedy evaluation return at each evaluation step.
    :param progress: Numeric ``progress.csv`` columns.
    :param wall_s: Wall-clock seconds of its processes (``runs.csv``), ``None`` when not recorded.
    :param cpu_s: CPU seconds of its processes, ``None`` when not recorded.
    :param steps_trained: Env steps those processes trained.
    :param complete: Whether it reached its budget.
    """

    spec: RunSpec
    eval_curve: RunCurve
    progress: dict[str, np.ndarray]
    wall_s: float | None
    cpu_s: float | None
    steps_trained: int
    complete: bool

    def column_curve(self, column: str) -> RunCurve | None:
        """:return: A ``progress.csv`` column against env steps (rows where it is logged), or ``None``."""
        if column not in self.progress or TIMESTEPS_COLUMN not in self.progress:
            return None
        x, y = self.progress[TIMESTEPS_COLUMN], self.progress[column]
        known = ~np.isnan(x) & ~np.isnan(y)
        if not known.any():
            return None
        x, y = x[known], y[known]
        order = np.argsort(x, kind="stable")
        # Several rows can share a step (training and evaluation dumps): keep the last of each.
        x, y = x[order], y[order]
        last = np.r_[x[1:] != x[:-1], True]
        return RunCurve(self.eval_curve.folder, self.eval_curve.config, x[last], y[last])


def load_runs(results: Path, plan: Plan, partial: bool = False) -> dict[str, RunData]:
    """
    Read every run of the plan that has results.

    :param results: The results folder.
    :param plan: Its plan.
    :param partial: Also use runs that have not reached their budget yet (their evaluations so far).
    :return: Run id to its data, for the complete (or, with ``partial``, evaluated) runs.
    """
    wall: dict[str, float] = {}
    cpu: dict[str, float | None] = {}
    steps: dict[str, int] = {}
    for row in read_run_rows(results):
        run_id, trained = row["run_id"], int(row["end_step"]) - int(row["start_step"])
        wall[run_id] = wall.get(run_id, 0.0) + float(row["wall_s"])
        # A row without CPU time (an older runs.csv) leaves the run's CPU time unknown.
        previous = cpu.get(run_id, 0.0)
        cpu[run_id] = None if previous is None or not row.get("cpu_s") else previous + float(row["cpu_s"])
        steps[run_id] = steps.get(run_id, 0) + max(trained, 0)
    runs = {}
    for spec in plan.runs:
        folder = find_run_folder(results / spec.root, spec.task)
        if folder is None:
            continue
        complete = is_complete(folder, spec.budget, spec.eval_freq)
        evaluations = read_evaluations(folder)
        if not (complete or (partial and evaluations is not None and len(evaluations.timesteps) > 0)):
            continue
        assert evaluations is not None
        curve = RunCurve(
            folder, read_run_config(folder), evaluations.timesteps.astype(float), evaluations.results.mean(axis=1)
        )
        progress = read_progress(folder) if (folder / "progress.csv").is_file() else {}
        i = spec.run_id
        runs[i] = RunData(spec, curve, progress, wall.get(i), cpu.get(i), steps.get(i, 0), complete)
    return runs


# ---- the random policy -----------------------------------------------------------------------------------


def random_policy_returns(task_id: str, episodes: int, seed: int = EVAL_SEED_OFFSET) -> np.ndarray:
    """Team returns of a uniformly random joint policy, ``[episodes]`` (seeded ``seed, seed + 1, ...``)."""
    return random_task_returns(task_id, episodes, seed)


def random_baselines(results: Path, tasks: Sequence[str], episodes: int) -> dict[str, dict[str, float]]:
    """
    The random policy's return per task, measured once and cached in ``<results>/random_policy.json``.

    :param results: The results folder.
    :param tasks: Tasks.
    :param episodes: Episodes per task (a cached entry with another count is measured again).
    :return: Task to ``{"mean", "std", "episodes", "seed"}``.
    """
    path = results / RANDOM_FILE
    cache = json.loads(path.read_text()) if path.is_file() else {}
    changed = False
    for task in tasks:
        if cache.get(task, {}).get("episodes") != episodes:
            returns = random_policy_returns(task, episodes)
            cache[task] = {"mean": returns.mean(), "std": returns.std(), "episodes": episodes}
            cache[task]["seed"] = EVAL_SEED_OFFSET
            changed = True
    if changed:
        path.write_text(json.dumps(cache, indent=1) + "\n")
    return {task: cache[task] for task in tasks}


# ---- aggregation ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SeedCurve:
    """
    Mean ± std across seeds on the seeds' common steps (``marl.plotting.aggregate``).

    :param x: Env steps.
    :param mean: Mean over seeds.
    :param std: Std over seeds.
    :param n_runs: Seeds.
    """

    x: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    n_runs: int

    def to_dict(self) -> dict[str, Any]:
        """:return: JSON-able lists."""
        return {"x": self.x.tolist(), "mean": self.mean.tolist(), "std": self.std.tolist(), "n_runs": self.n_runs}


def seed_curve(curves: Sequence[RunCurve | None]) -> SeedCurve | None:
    """:return: The seeds' mean ± std curve, or ``None`` without curves."""
    present = [curve for curve in curves if curve is not None]
    if not present:
        return None
    x, mean, std = aggregate(present)
    return SeedCurve(x, mean, std, len(present))


def values_at(curves: Sequence[RunCurve], step: int) -> np.ndarray:
    """
    Each run's value at ``step``: its latest point at or before it (the point itself on a shared grid).

    :param curves: One curve per seed.
    :param step: Env steps.
    :return: ``[n]`` values of the runs that have a point by then.
    """
    values = []
    for curve in curves:
        before = np.flatnonzero(curve.x <= step)
        if len(before):
            values.append(curve.returns[before[-1]])
    return np.array(values)


def first_step_reaching(curve: SeedCurve, threshold: float) -> float | None:
    """:return: The first step at which the seed-mean curve is at or above ``threshold``, else ``None``."""
    reached = np.flatnonzero(curve.mean >= threshold)
    return float(curve.x[reached[0]]) if len(reached) else None


def threshold_return(
    random_return: float, plain_final: float, plain_spread: float = 0.0, fraction: float = THRESHOLD_FRACTION
) -> float | None:
    """
    The steps-to-threshold target: ``fraction`` of the way from the random policy's return to the plain
    learner's final return.

    :param random_return: Mean return of the uniform-random policy.
    :param plain_final: The plain learner's seed-mean final evaluation return.
    :param plain_spread: The std over seeds of that final return.
    :param fraction: 0.9 in the report.
    :return: The target, or ``None`` when the plain learner did not beat random by more than its seeds' spread
        (there is no way to go, or it is noise, and any method "reaches" it by chance).
    """
    if plain_final - random_return <= plain_spread:
        return None
    return random_return + fraction * (plain_final - random_return)


def speedup(plain_steps: float | None, prompted_steps: float | None) -> float | None:
    """:return: ``plain / prompted`` steps to the threshold, ``None`` unless both reached it."""
    if plain_steps is None or prompted_steps is None:
        return None
    return plain_steps / prompted_steps


def mean_std(values: np.ndarray) -> tuple[float, float] | None:
    """:return: Mean and (population) std, or ``None`` for no values."""
    values = np.asarray(values, dtype=float)
    values = values[~np.isnan(values)]
    return (float(values.mean()), float(values.std())) if len(values) else None


# ---- formatting ------------------------------------------------------------------------------------------


def format_steps(steps: float | None) -> str:
    """:return: ``"7.5k"``, ``"50k"``, ``"600"``; :data:`NOT_REACHED` for ``None``."""
    if steps is None:
        return NOT_REACHED
    if steps >= 1000:
        return f"{steps / 1000:.4g}k"
    return f"{steps:.0f}"


def format_mean_std(value: tuple[float, float] | None, digits: int = 2, bold: bool = False) -> str:
    """:return: ``"-57.81 ± 5.73"`` (bold when asked), :data:`NO_VALUE` for no value."""
    if value is None:
        return NO_VALUE
    text = f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"
    return f"**{text}**" if bold else text


def format_ratio(value: float | None) -> str:
    """:return: ``"2.50x"`` (with a times sign) or :data:`NO_VALUE`."""
    return NO_VALUE if value is None or not math.isfinite(value) else f"{value:.2f}{TIMES}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """:return: A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def bold_best(cells: Sequence[tuple[float, float] | None], digits: int = 2) -> list[str]:
    """:return: The cells formatted, the highest mean in bold (all ties bold)."""
    means = [cell[0] for cell in cells if cell is not None]
    best = max(means) if means else None
    return [format_mean_std(cell, digits, bold=cell is not None and cell[0] == best) for cell in cells]


# ---- the report --------------------------------------------------------------------------------------------


INTERPRETATION_FILE = "interpretation.md"


class Report:
    """
    The aggregated numbers of a results folder, and their markdown and figures.

    :param results: The results folder.
    :param partial: Also use runs that have not finished.
    """

    def __init__(self, results: Path, partial: bool = False) -> None:
        self.results = results
        self.plan = load_plan(results)
        self.profile = self.plan.profile
        self.partial = partial
        self.runs = load_runs(results, self.plan, partial)
        self.random = random_baselines(results, self.profile.all_tasks, self.profile.random_episodes)
        summary_path = results / SUMMARY_FILE
        self.summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
        collaborative_path = results / COLLABORATIVE_FILE
        self.collaborative: dict[str, Any] = (
            json.loads(collaborative_path.read_text()) if collaborative_path.is_file() else {}
        )
        self.methods = [
            (task, algo, prompt)
            for task in self.profile.all_tasks
            for algo in self.profile.grid_of(task)[0]
            for prompt in self.prompts_of(task)
        ]

    def prompts_of(self, task: str) -> list[str]:
        """:return: The prompt modes run on ``task``, in the paper's column order."""
        return sorted(self.profile.grid_of(task)[1], key=PROMPT_ORDER.index)

    def tasks_of(self, algo: str) -> list[str]:
        """:return: The tasks ``algo`` runs on (the main grid's or the single-agent comparison's)."""
        return [task for task in self.profile.all_tasks if algo in self.profile.grid_of(task)[0]]

    # -- per method ------------------------------------------------------------------------------------

    def method_runs(self, task: str, algo: str, prompt: str) -> list[RunData]:
        """:return: The runs (seeds) of a main-grid method that have results."""
        return [self.runs[i] for i in self.plan.methods[method_key(task, algo, prompt)] if i in self.runs]

    def eval_curve(self, runs: Sequence[RunData]) -> SeedCurve | None:
        """:return: Seed mean ± std of the greedy evaluation return."""
        return seed_curve([run.eval_curve for run in runs])

    def checkpoint_curve(self, runs: Sequence[RunData], key: str) -> SeedCurve | None:
        """
        :param runs: Seeds of one prompted method.
        :param key: ``"collaborative"``, ``"utility"`` or ``"prompted_ratio"`` of ``collaborative.json``.
        :return: Seed mean ± std at the checkpoints evaluated by ``benchmarks/collaborative.py``.
        """
        curves = []
        for run in runs:
            rows = self.collaborative.get(run.spec.run_id)
            if rows is not None and rows["steps"]:
                x, y = np.asarray(rows["steps"], dtype=float), np.asarray(rows[key], dtype=float)
                curves.append(RunCurve(run.eval_curve.folder, run.eval_curve.config, x, y))
        return seed_curve(curves)

    def threshold(self, task: str, algo: str) -> float | None:
        """:return: The steps-to-threshold target of ``algo`` on ``task``, ``None`` if undefined."""
        curve = self.eval_curve(self.method_runs(task, algo, PROMPT_NONE))
        if curve is None:
            return None
        return threshold_return(self.random[task]["mean"], float(curve.mean[-1]), float(curve.std[-1]))

    def seconds_per_1k(self, runs: Sequence[RunData], cpu: bool = False) -> tuple[float, float] | None:
        """:return: Mean ± std over seeds of wall-clock (or CPU) seconds per 1000 env steps."""
        seconds = [(run.cpu_s if cpu else run.wall_s, run.steps_trained) for run in runs]
        return mean_std(np.array([s / n * 1000 for s, n in seconds if s and n > 0]))

    def diagnostic(self, runs: Sequence[RunData], column: str, how: str) -> tuple[float, float] | None:
        """
        :param runs: Seeds of one method.
        :param column: A ``progress.csv`` column.
        :param how: ``"mean"`` (over the run's rows) or ``"final"`` (the last row).
        :return: Mean ± std over seeds.
        """
        values = []
        for run in runs:
            curve = run.column_curve(column)
            if curve is not None:
                values.append(curve.returns.mean() if how == "mean" else curve.returns[-1])
        return mean_std(np.array(values))

    # -- sections ----------------------------------------------------------------------------------------

    def return_table(self, algo: str, column: str | None = None) -> str:
        """
        The paper's Table 1/2 layout for one algorithm: a row per (task, step), a column per prompt mode.

        :param algo: Algorithm.
        :param column: ``None`` for the greedy evaluation return, else a ``progress.csv`` column.
        :return: Markdown.
        """
        tasks = self.tasks_of(algo)
        prompts = self.prompts_of(tasks[0])
        header = ["task", "steps", *(method_label(algo, p) for p in prompts)]
        rows = []
        for task in tasks:
            n_seeds = len(self.profile.grid_of(task)[2])
            for step in self.profile.report_steps:
                cells, counts = [], []
                for prompt in prompts:
                    runs = self.method_runs(task, algo, prompt)
                    curves = [r.eval_curve if column is None else r.column_curve(column) for r in runs]
                    values = values_at([c for c in curves if c is not None], step)
                    cells.append(mean_std(values))
                    counts.append(len(values))
                texts = bold_best(cells)
                texts = [t if n in (0, n_seeds) else f"{t} (n={n})" for t, n in zip(texts, counts)]
                rows.append([task, format_steps(step), *texts])
        return markdown_table(header, rows)

    def threshold_rows(self) -> list[dict[str, Any]]:
        """:return: Per (task, algo): random and plain-final returns, the target, steps per mode, speed-ups."""
        rows = []
        for task in self.profile.all_tasks:
            for algo in self.profile.grid_of(task)[0]:
                plain = self.eval_curve(self.method_runs(task, algo, PROMPT_NONE))
                target = self.threshold(task, algo)
                row: dict[str, Any] = {"task": task, "algo": algo, "random": self.random[task]["mean"]}
                row["plain_final"] = None if plain is None else float(plain.mean[-1])
                row["plain_final_std"] = None if plain is None else float(plain.std[-1])
                row["threshold"] = target
                row["steps"], row["speedup"] = {}, {}
                for prompt in self.prompts_of(task):
                    curve = self.eval_curve(self.method_runs(task, algo, prompt))
                    row["steps"][prompt] = (
                        None if curve is None or target is None else first_step_reaching(curve, target)
                    )
                for prompt in self.prompts_of(task):
                    if prompt != PROMPT_NONE:
                        row["speedup"][prompt] = speedup(row["steps"].get(PROMPT_NONE), row["steps"][prompt])
                rows.append(row)
        return rows

    def threshold_table(self, rows: Sequence[dict[str, Any]]) -> str:
        """:return: Markdown of :meth:`threshold_rows`."""
        prompts = sorted({p for task in self.profile.all_tasks for p in self.prompts_of(task)}, key=PROMPT_ORDER.index)
        prompted = [p for p in prompts if p != PROMPT_NONE]
        header = ["task", "algo", "random", "plain final", "threshold"]
        header += [f"{MODE_NAMES[p]} steps" for p in prompts]
        header += [f"speed-up {p}" for p in prompted]
        lines = []
        for row in rows:
            cells = [row["task"], row["algo"].upper(), f"{row['random']:.2f}"]
            cells.append(NO_VALUE if row["plain_final"] is None else f"{row['plain_final']:.2f}")
            if row["threshold"] is None:
                why = "no plain runs" if row["plain_final"] is None else "plain not clearly above random"
                cells.append(f"{NO_VALUE} ({why})")
                cells += [NO_VALUE] * (len(prompts) + len(prompted))
            else:
                cells.append(f"{row['threshold']:.2f}")
                cells += [format_steps(row["steps"][p]) if p in row["steps"] else NO_VALUE for p in prompts]
                cells += [format_ratio(row["speedup"].get(p)) for p in prompted]
            lines.append(cells)
        return markdown_table(header, lines)

    def wall_table(self) -> tuple[str, list[dict[str, Any]]]:
        """:return: Markdown and rows of wall-clock and CPU seconds per 1k steps, and prompted / plain ratios."""
        rows, lines = [], []
        for task, algo, prompt in self.methods:
            row: dict[str, Any] = {"task": task, "algo": algo, "prompt": prompt}
            cells = [task, method_label(algo, prompt)]
            for kind, cpu in (("wall", False), ("cpu", True)):
                cost = self.seconds_per_1k(self.method_runs(task, algo, prompt), cpu)
                plain = self.seconds_per_1k(self.method_runs(task, algo, PROMPT_NONE), cpu)
                ratio = None if cost is None or plain is None or prompt == PROMPT_NONE else cost[0] / plain[0]
                row[f"{kind}_s_per_1k"], row[f"{kind}_overhead"] = cost, ratio
                cells += [format_mean_std(cost), format_ratio(ratio)]
            rows.append(row)
            lines.append(cells)
        header = ["task", "method", "wall-clock s / 1k steps", "overhead (wall)", "CPU s / 1k steps", "overhead (CPU)"]
        return markdown_table(header, lines), rows

    def diagnostics_table(self) -> tuple[str, list[dict[str, Any]]]:
        """:return: Markdown and rows of the prompting diagnostics per prompted method."""
        rows, lines = [], []
        for task, algo, prompt in self.methods:
            if prompt == PROMPT_NONE:
                continue
            runs = self.method_runs(task, algo, prompt)
            row: dict[str, Any] = {"task": task, "algo": algo, "prompt": prompt}
            row["ratio_mean"] = self.diagnostic(runs, PROMPT_RATIO, "mean")
            row["ratio_final"] = self.diagnostic(runs, PROMPT_RATIO, "final")
            row["relay_step"] = self.diagnostic(runs, "prompt/relay_step", "mean")
            row["tree_nodes"] = self.diagnostic(runs, "prompt/tree_nodes", "final")
            row["predictor_acc"] = self.diagnostic(runs, "prompt/predictor_acc", "final")
            rows.append(row)
            lines.append(
                [
                    task,
                    method_label(algo, prompt),
                    format_mean_std(row["ratio_mean"], 3),
                    format_mean_std(row["ratio_final"], 3),
                    format_mean_std(row["relay_step"], 1),
                    format_mean_std(row["tree_nodes"], 0),
                    format_mean_std(row["predictor_acc"], 3),
                ]
            )
        header = ["task", "method", "prompted-step ratio (mean)", "(final)", "relay step", "nodes (final)"]
        header.append("predictor acc (final)")
        return markdown_table(header, lines), rows

    def ablation_section(self, name: str) -> tuple[str, list[dict[str, Any]]]:
        """:return: Markdown and rows of one ablation: a row per value, returns at the report steps and more."""
        ablation = next(a for a in self.profile.ablations if a.name == name)
        target = self.threshold(ablation.task, ablation.algo)
        columns: list[list[tuple[float, float] | None]] = [[] for _ in self.profile.report_steps]
        rows = []
        for value, ids in self.plan.ablations[name]:
            runs = [self.runs[i] for i in ids if i in self.runs]
            curve = self.eval_curve(runs)
            for column, step in zip(columns, self.profile.report_steps):
                column.append(mean_std(values_at([r.eval_curve for r in runs], step)))
            rows.append(
                {
                    "value": value,
                    "runs": len(runs),
                    "steps_to_threshold": None
                    if curve is None or target is None
                    else first_step_reaching(curve, target),
                    "ratio_mean": self.diagnostic(runs, PROMPT_RATIO, "mean"),
                    "tree_nodes": self.diagnostic(runs, "prompt/tree_nodes", "final"),
                    "curve": None if curve is None else curve.to_dict(),
                }
            )
        formatted = [bold_best(column) for column in columns]
        lines = []
        for i, row in enumerate(rows):
            cells = [f"{ablation.param.split('.')[-1]} = {format_param_value(row['value'])}", str(row["runs"])]
            cells += [column[i] for column in formatted]
            cells.append(NO_VALUE if target is None else format_steps(row["steps_to_threshold"]))
            cells += [format_mean_std(row["ratio_mean"], 3), format_mean_std(row["tree_nodes"], 0)]
            lines.append(cells)
        header = ["setting", "seeds", *(f"eval @ {format_steps(s)}" for s in self.profile.report_steps)]
        header += ["steps to threshold", "prompted-step ratio", "tree nodes"]
        what = f"{method_label(ablation.algo, ablation.prompt)} on {ablation.task}"
        goal = NO_VALUE if target is None else f"{target:.2f}"
        text = f"### {ablation.title}\n\n{what}; threshold {goal} (as in the steps-to-threshold table).\n\n"
        return text + markdown_table(header, lines), rows

    def collaborative_table(self) -> tuple[str, list[dict[str, Any]]]:
        """:return: Markdown and rows: per prompted method, both controllers' returns at each checkpoint."""
        rows, lines = [], []
        steps: list[float] = []
        for task, algo, prompt in self.methods:
            runs = self.method_runs(task, algo, prompt)
            curves = {key: self.checkpoint_curve(runs, key) for key in ("collaborative", "utility", "prompted_ratio")}
            if prompt == PROMPT_NONE or curves["collaborative"] is None:
                continue
            row: dict[str, Any] = {"task": task, "algo": algo, "prompt": prompt}
            row.update({key: curve.to_dict() for key, curve in curves.items() if curve is not None})
            rows.append(row)
            steps = sorted(set(steps) | set(curves["collaborative"].x.tolist()))
        for row in rows:
            cells = [row["task"], method_label(row["algo"], row["prompt"])]
            for step in steps:
                values = {
                    key: dict(zip(row[key]["x"], zip(row[key]["mean"], row[key]["std"])))
                    for key in ("collaborative", "utility")
                }
                both = [values[key].get(step) for key in ("collaborative", "utility")]
                cells.append(NO_VALUE if None in both else f"{both[0][0]:.2f} ({both[1][0]:.2f})")
            cells.append(f"{row['prompted_ratio']['mean'][-1]:.2f}")
            lines.append(cells)
        header = ["task", "method", *(f"@ {format_steps(step)}" for step in steps), "prompted-step ratio (last)"]
        return markdown_table(header, lines), rows

    def findings(self, threshold_rows: Sequence[dict[str, Any]], diagnostics: Sequence[dict[str, Any]]) -> str:
        """:return: The "what came out" paragraphs, generated from the numbers only."""
        budget = format_steps(self.profile.budget)
        lines: list[str] = []
        not_helped: list[str] = []
        compared = False
        for row in threshold_rows:
            task, algo = row["task"], row["algo"]
            plain_label = method_label(algo, PROMPT_NONE)
            if row["threshold"] is None:
                why = (
                    "there are no plain runs yet"
                    if row["plain_final"] is None
                    else f"plain {plain_label} ended at {row['plain_final']:.2f} ± {row['plain_final_std']:.2f}, not "
                    f"above random ({row['random']:.2f}) by more than its seeds' spread, so reaching 90 % of the way "
                    "would be chance"
                )
                lines.append(f"- **{task}, {plain_label}**: no threshold: {why}.")
                continue
            parts = [
                f"- **{task}, {plain_label}**: threshold {row['threshold']:.2f} (random {row['random']:.2f}, "
                f"plain final {row['plain_final']:.2f}). "
                f"Plain reached it at {format_steps(row['steps'].get(PROMPT_NONE))}"
            ]
            for prompt, steps in row["steps"].items():
                if prompt == PROMPT_NONE:
                    continue
                label = method_label(algo, prompt)
                ratio = row["speedup"].get(prompt)
                compared = True
                if steps is None:
                    parts.append(f"{label} did not reach it within {budget}")
                    not_helped.append(f"{label} on {task}")
                elif ratio is None:
                    parts.append(f"{label} at {format_steps(steps)}")
                else:
                    relation = "sooner" if ratio > 1 else "later" if ratio < 1 else "at the same step"
                    parts.append(f"{label} at {format_steps(steps)} ({format_ratio(ratio)}, {relation})")
                    if ratio <= 1:
                        not_helped.append(f"{label} on {task}")
                end = self._final(task, algo, prompt), self._final(task, algo, PROMPT_NONE)
                if end[0] is not None and end[1] is not None:
                    diff = end[0][0] - end[1][0]
                    spread = math.hypot(end[0][1], end[1][1])
                    size = "within" if abs(diff) <= spread else "beyond"
                    parts[-1] += (
                        f"; at {budget} {end[0][0]:.2f} vs {end[1][0]:.2f} ({diff:+.2f}, {size} the seeds' spread)"
                    )
                diag = next(
                    (d for d in diagnostics if (d["task"], d["algo"], d["prompt"]) == (task, algo, prompt)), None
                )
                if diag is not None and diag["ratio_mean"] is not None:
                    parts[-1] += f", prompted-step ratio {diag['ratio_mean'][0]:.3f}"
                    if diag["tree_nodes"] is not None:
                        parts[-1] += f", {diag['tree_nodes'][0]:.0f} nodes"
                    if diag["predictor_acc"] is not None:
                        parts[-1] += f", predictor accuracy {diag['predictor_acc'][0]:.2f}"
            lines.append("; ".join(parts) + ".")
        if not_helped:
            lines.append(
                "- Prompting did **not** reach the threshold sooner than the plain learner for: "
                f"{', '.join(not_helped)}."
            )
        elif compared:
            lines.append("- Every prompted method compared reached the threshold sooner than its plain learner.")
        # The reading of whoever ran the grid, kept with the results set so the report can be regenerated.
        interpretation = self.results / INTERPRETATION_FILE
        if interpretation.is_file():
            lines.append("\n**Interpretation.** " + interpretation.read_text().strip())
        else:
            lines.append(f"\n> Interpretation: _(to be written by whoever ran the grid, in {INTERPRETATION_FILE})_")
        return "\n".join(lines)

    def _final(self, task: str, algo: str, prompt: str) -> tuple[float, float] | None:
        runs = self.method_runs(task, algo, prompt)
        return mean_std(values_at([r.eval_curve for r in runs], self.profile.budget))

    # -- figures -----------------------------------------------------------------------------------------

    def plot_methods(
        self, path: Path, column: str | None, ylabel: str, title: str, prompted_only: bool = False
    ) -> bool:
        """
        One panel per task, one line (seed mean) and band (± std) per method.

        :param path: PNG file.
        :param column: ``None`` for the evaluation return, else a ``progress.csv`` column.
        :param ylabel: Y axis label.
        :param title: Figure title.
        :param prompted_only: Leave out the plain learners (prompting diagnostics).
        :return: Whether anything was drawn (nothing is written otherwise).
        """
        figure, axes = _figure(len(self.profile.all_tasks))
        drawn = False
        for ax, task in zip(axes, self.profile.all_tasks):
            for index, algo in enumerate(self.profile.grid_of(task)[0]):
                for prompt in self.prompts_of(task):
                    if prompted_only and prompt == PROMPT_NONE:
                        continue
                    groups = figure_groups(self.method_runs(task, algo, prompt))
                    for marker, (settings, runs) in zip(_markers(len(groups)), groups):
                        curve = seed_curve([r.eval_curve if column is None else r.column_curve(column) for r in runs])
                        if curve is not None:
                            label = _label(method_label(algo, prompt), settings, curve.n_runs)
                            style = ALGO_STYLES[index % len(ALGO_STYLES)]
                            _band(ax, curve, label, PROMPT_COLORS[prompt], style, marker)
                            drawn = True
            if column in (None, TRAIN_RETURN):
                ax.axhline(self.random[task]["mean"], color="black", lw=0.8, ls=":", label="random policy")
            _finish_axes(ax, task, ylabel)
        figure.suptitle(title)
        if drawn:
            figure.savefig(path, dpi=100)
        return drawn

    def plot_collaborative(self, path: Path) -> bool:
        """
        A panel per (algorithm, task): each prompted method's collaborative-controller return (solid, ± std) and
        its utility policy's at the same checkpoints (dashed), with the plain learner's evaluation curve.

        :return: Whether a figure was written.
        """
        algos, tasks = self.profile.algos, self.profile.tasks
        figure, grid = _figure_grid(len(algos), len(tasks))
        drawn = False
        for algo, row in zip(algos, grid):
            for task, ax in zip(tasks, row):
                plain_groups = figure_groups(self.method_runs(task, algo, PROMPT_NONE))
                for marker, (settings, runs) in zip(_markers(len(plain_groups)), plain_groups):
                    plain = self.eval_curve(runs)
                    if plain is not None:
                        label = _label(algo.upper(), settings)
                        ax.plot(
                            plain.x, plain.mean, color=PROMPT_COLORS[PROMPT_NONE], ls=":", marker=marker, label=label
                        )
                for prompt in sorted(set(self.profile.prompts) - {PROMPT_NONE}, key=PROMPT_ORDER.index):
                    for settings, runs in figure_groups(self.method_runs(task, algo, prompt)):
                        collaborative = self.checkpoint_curve(runs, "collaborative")
                        utility = self.checkpoint_curve(runs, "utility")
                        if collaborative is None or utility is None:
                            continue
                        label, color = _label(method_label(algo, prompt), settings), PROMPT_COLORS[prompt]
                        _band(ax, collaborative, f"{label} collaborative ({collaborative.n_runs})", color, "-")
                        ax.plot(utility.x, utility.mean, color=color, ls="--", marker=".", label=f"{label} utility")
                        drawn = True
                _finish_axes(ax, f"{task}, {algo.upper()}", "greedy return")
        figure.suptitle("Collaborative controller (predictor until the switch, then utility): not the evaluation")
        if drawn:
            figure.savefig(path, dpi=100)
        return drawn

    def plot_ablations(self, path: Path) -> bool:
        """:return: Whether a figure (one panel per ablation, one line per value) was written."""
        if not self.profile.ablations:
            return False
        figure, axes = _figure(len(self.profile.ablations))
        drawn = False
        for ax, ablation in zip(axes, self.profile.ablations):
            colors = iter(_palette(len(self.plan.ablations[ablation.name])))
            for value, ids in self.plan.ablations[ablation.name]:
                groups = figure_groups([self.runs[i] for i in ids if i in self.runs])
                color = next(colors)
                for marker, (settings, runs) in zip(_markers(len(groups)), groups):
                    curve = self.eval_curve(runs)
                    if curve is not None:
                        name = f"{ablation.param.split('.')[-1]}={format_param_value(value)}"
                        _band(ax, curve, _label(name, settings, curve.n_runs), color, "-", marker)
                        drawn = True
            _finish_axes(ax, textwrap.fill(ablation.title, TITLE_WIDTH), "greedy evaluation return")
        figure.suptitle("Ablations: greedy evaluation return")
        if drawn:
            figure.savefig(path, dpi=100)
        return drawn

    # -- output ------------------------------------------------------------------------------------------

    def write(self, out: Path, scaling: Path | None = None) -> dict[str, Any]:
        """
        Write the markdown report, its figures (next to it, named after the profile) and ``report.json``.

        :param out: The markdown file.
        :param scaling: A ``benchmarks/scaling.py`` output folder to include as its own section.
        :return: The aggregated numbers (the content of ``report.json``).
        """
        out.parent.mkdir(parents=True, exist_ok=True)
        name = self.profile.name
        figures = {
            "eval": out.parent / f"{name}_eval.png",
            "train": out.parent / f"{name}_train_return.png",
            "ratio": out.parent / f"{name}_prompt_ratio.png",
            "ablations": out.parent / f"{name}_ablations.png",
            "collaborative": out.parent / f"{name}_collaborative.png",
        }
        drawn = {
            "eval": self.plot_methods(
                figures["eval"], None, "greedy evaluation return", "Greedy evaluation return (utility policy only)"
            ),
            "train": self.plot_methods(
                figures["train"],
                TRAIN_RETURN,
                "training-episode return",
                "Training-episode return (ε-greedy + predictor; not the evaluation)",
            ),
            "ratio": self.plot_methods(
                figures["ratio"], PROMPT_RATIO, "prompted-step ratio", "Prompted-step ratio (paper Fig. 9)", True
            ),
            "ablations": self.plot_ablations(figures["ablations"]),
            "collaborative": self.plot_collaborative(figures["collaborative"]),
        }
        thresholds = self.threshold_rows()
        wall_md, wall_rows = self.wall_table()
        diag_md, diag_rows = self.diagnostics_table()
        ablations = {a.name: self.ablation_section(a.name) for a in self.profile.ablations}
        collaborative_md, collaborative_rows = self.collaborative_table()
        text = self._markdown(out, figures, drawn, thresholds, wall_md, diag_md, diag_rows, ablations)
        if collaborative_rows:
            text += "\n" + self._collaborative_markdown(figures, collaborative_md)
        if scaling is not None:
            text += "\n" + scaling_section(scaling, out.parent / f"{name}_scaling.png")
        out.write_text(text)
        data = {
            "profile": self.profile.to_dict(),
            "runs_planned": len(self.plan.runs),
            "runs_used": len(self.runs),
            "partial": self.partial,
            "random_policy": self.random,
            "methods": {
                method_key(task, algo, prompt): self._method_summary(task, algo, prompt)
                for task, algo, prompt in self.methods
            },
            "steps_to_threshold": thresholds,
            "wall_clock": wall_rows,
            "prompting": diag_rows,
            "ablations": {name: rows for name, (_, rows) in ablations.items()},
            "collaborative": collaborative_rows,
            "grid": self.summary,
        }
        (self.results / REPORT_FILE).write_text(json.dumps(data, indent=1, default=_jsonable) + "\n")
        return data

    def _single_agent_note(self) -> str:
        grid = self.profile.single_agent
        if grid is None:
            return ""
        algos, seeds = ", ".join(a.upper() for a in grid.algos), ", ".join(map(str, grid.seeds))
        return (
            f"Single-agent comparison (the paper's DRQN vs PromptedDRQN): {algos} {TIMES} {'/'.join(grid.prompts)} "
            f"on {', '.join(grid.tasks)}, seeds {seeds}, same "
            "budget and evaluation schedule, evaluated by SB3's `EvalCallback` (greedy, the same episode seeds at "
            "every evaluation); its rows appear in every table below.\n"
        )

    def _collaborative_markdown(self, figures: dict[str, Path], table: str) -> str:
        command = f"python benchmarks/collaborative.py --results {_display(self.results)}"
        episodes = "/".join(map(str, sorted({rows["episodes"] for rows in self.collaborative.values()})))
        return "\n".join(
            [
                "## Collaborative controller (a second figure, not the evaluation)\n",
                f"From `{command}`: every checkpoint of each prompted run, evaluated greedily on the run's own "
                f"evaluation seeds ({episodes} episodes) with the controller that acts in prompted "
                "training: the contextual predictor until the switch fires, then the utility network. The tables "
                "and thresholds above use the utility network alone; this is only what the paper's learning "
                "curves may have shown. Cells: collaborative (utility alone at the same checkpoint); the last "
                "column is the share of evaluation steps the predictor drove at the last checkpoint.\n",
                f"![collaborative controller]({figures['collaborative'].name})\n",
                table + "\n",
            ]
        )

    def _method_summary(self, task: str, algo: str, prompt: str) -> dict[str, Any]:
        runs = self.method_runs(task, algo, prompt)
        evaluation = self.eval_curve(runs)
        train = seed_curve([r.column_curve(TRAIN_RETURN) for r in runs])
        ratio = seed_curve([r.column_curve(PROMPT_RATIO) for r in runs])
        return {
            "seeds": [r.spec.seed for r in runs],
            "eval_at": {
                str(s): mean_std(values_at([r.eval_curve for r in runs], s)) for s in self.profile.report_steps
            },
            "eval_curve": None if evaluation is None else evaluation.to_dict(),
            "train_return_curve": None if train is None else train.to_dict(),
            "prompt_ratio_curve": None if ratio is None else ratio.to_dict(),
        }

    def _markdown(
        self,
        out: Path,
        figures: dict[str, Path],
        drawn: dict[str, bool],
        thresholds: list[dict[str, Any]],
        wall_md: str,
        diag_md: str,
        diag_rows: list[dict[str, Any]],
        ablations: dict[str, tuple[str, list[dict[str, Any]]]],
    ) -> str:
        profile = self.profile
        complete = sum(run.complete for run in self.runs.values())
        seeds = ", ".join(map(str, profile.seeds))

        def image(key: str, alt: str) -> str:
            return f"![{alt}]({figures[key].name})\n" if drawn[key] else f"_({alt}: no data yet)_\n"

        grid_time = ""
        invocations = [] if self.summary is None else self.summary.get("invocations", [])
        if invocations:
            jobs = sorted({inv["jobs"] for inv in invocations})
            loads = [inv["load_at_start"] for inv in invocations if "load_at_start" in inv]
            grid_time = (
                f" The grid took {self.summary['total_wall_s'] / 3600:.2f} h of wall-clock over {len(invocations)} "
                f"invocation(s) with --jobs {'/'.join(map(str, jobs))}"
                + (f" on {invocations[-1]['cpus']} CPUs" if "cpus" in invocations[-1] else "")
                + (f" (1-min load average at start: {', '.join(f'{x:.1f}' for x in loads)})" if loads else "")
                + "."
            )
        parts = [
            f"# Results: the `{profile.name}` profile\n",
            f"Generated by `python benchmarks/report.py --results {_display(self.results)} --out {_display(out)}` "
            f"from runs of `python benchmarks/reproduce.py --profile {profile.name} --results {_display(self.results)}`"
            f" (profile `zoo_configs/profiles/{profile.name}.yml`).\n",
            f"{complete} of {len(self.plan.runs)} planned runs are complete"
            + (f", {len(self.runs) - complete} more are used as they stand (--partial)" if self.partial else "")
            + f". Every run: {format_steps(profile.budget)} env steps, seeds {seeds} (main grid), greedy evaluation of "
            f"the utility policy (no predictor) every {format_steps(profile.eval_freq)} steps on separate eval envs, "
            f"{profile.eval_episodes} episodes per point; plain and prompted runs share every hyperparameter of "
            f"`zoo_configs/{profile.conf + '/' if profile.conf else ''}<algo>.yml`.{grid_time}\n",
            self._single_agent_note(),
            "Mean ± std over seeds. The random policy's return is measured here "
            f"({profile.random_episodes} uniform-random episodes per task, `{RANDOM_FILE}`).\n",
            "## Greedy evaluation return\n",
            image("eval", "greedy evaluation return, mean ± std over seeds"),
        ]
        for number, algo in enumerate(profile.all_algos, start=1):
            parts.append(
                f"**Table {number}: {algo.upper()}**, evaluation return at fixed steps (best per row in bold)\n"
            )
            parts.append(self.return_table(algo) + "\n")
        parts += [
            "## Steps to threshold\n",
            f"Threshold: {THRESHOLD_FRACTION:.0%} of the way from the random policy's return to the plain learner's "
            "final evaluation return (seed mean); steps: the first evaluation at which the seed-mean return reaches "
            "it; speed-up: plain steps / prompted steps.\n",
            self.threshold_table(thresholds) + "\n",
            "## What came out\n",
            self.findings(thresholds, diag_rows) + "\n",
            "## Training-episode return (not the evaluation)\n",
            f"`{TRAIN_RETURN}`: the mean return of the last 100 training episodes, played ε-greedily and, for "
            "prompted runs, partly by the predictor. Shown so it can be compared with the evaluation above, which "
            "is the measure of the learned policy.\n",
            image("train", "training-episode return"),
        ]
        for algo in profile.all_algos:
            parts.append(f"**{algo.upper()}**, training-episode return at fixed steps\n")
            parts.append(self.return_table(algo, TRAIN_RETURN) + "\n")
        parts += [
            "## Cost\n",
            "Wall-clock and CPU time of each `marl train` process (start-up, evaluations and checkpoints included) "
            "per 1000 env steps; overhead: prompted / plain of the same algorithm. The runs shared the machine's "
            "cores with the grid's other jobs (and any other load), which inflates wall-clock but not CPU time.\n",
            wall_md + "\n",
            "## Prompting diagnostics\n",
            image("ratio", "prompted-step ratio over training"),
            "Prompted-step ratio: steps driven by the predictor / episode length, mean of the last 100 training "
            "episodes as logged (mean over the run's log rows, and the final value); relay step: the step at "
            "which the utility network took over; tree nodes (for the pool: trajectories kept); predictor action "
            "accuracy on its last training routes.\n",
            diag_md + "\n",
        ]
        if ablations:
            parts += ["## Ablations\n", image("ablations", "ablations, greedy evaluation return")]
            parts += [section + "\n" for section, _ in ablations.values()]
        return "\n".join(parts)


def scaling_section(folder: Path, figure_path: Path) -> str:
    """
    The agent-scaling section: the tables of ``benchmarks/scaling.py`` and a figure of cost against N.

    :param folder: Its output folder (``scaling.json``, ``scaling.md``).
    :param figure_path: PNG to write.
    :return: Markdown.
    """
    json_path, md_path = folder / "scaling.json", folder / "scaling.md"
    if not json_path.is_file() or not md_path.is_file():
        raise FileNotFoundError(
            f"{folder} has no scaling.json and scaling.md: run benchmarks/scaling.py --out {folder}"
        )
    rows = [row for row in json.loads(json_path.read_text())["rows"] if "error" not in row]
    figure, (cost, memory) = _figure(2)
    for prompt in sorted({row["prompt"] for row in rows}, key=PROMPT_ORDER.index):
        mine = sorted((row for row in rows if row["prompt"] == prompt), key=lambda row: row["n_agents"])
        n = [row["n_agents"] for row in mine]
        label = method_label("qmix", prompt)
        cost.plot(n, [row["cpu_s_per_1k"] for row in mine], "o-", color=PROMPT_COLORS[prompt], label=label)
        memory.plot(n, [row["peak_rss_mb"] for row in mine], "o-", color=PROMPT_COLORS[prompt], label=label)
    agents = sorted({row["n_agents"] for row in rows})
    cost.set_yscale("log")
    for ax, ylabel in ((cost, "CPU s / 1k training steps"), (memory, "peak RSS (MB)")):
        ax.set_xscale("log")
        ax.set_xticks(agents, [str(n) for n in agents], minor=False)
        ax.set_xticks([], minor=True)
        _finish_axes(ax, "spread-N", ylabel)
        ax.set_xlabel("agents N")
    figure.suptitle("Agent scaling (paper Fig. 5a)")
    figure.savefig(figure_path, dpi=100)
    command = f"python benchmarks/scaling.py --out {_display(folder)}"
    return (
        "## Agent scaling (paper Fig. 5a)\n\n"
        f"From `{command}`: short runs, so the returns show what each N reaches within its budget, not a "
        f"converged policy.\n\n![agent scaling]({figure_path.name})\n\n{md_path.read_text()}"
    )


def _display(path: Path) -> str:
    """:return: The path relative to the working directory when it is below it (no machine paths in docs)."""
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return path.name


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {value!r}")


def _figure_grid(rows: int, columns: int) -> tuple[Figure, list[list[Axes]]]:
    figure = Figure(figsize=(5.0 * columns, 4.2 * rows), layout="constrained")
    FigureCanvasAgg(figure)  # headless, whatever backend is configured
    return figure, [list(row) for row in figure.subplots(rows, columns, squeeze=False)]


def _figure(panels: int) -> tuple[Figure, list[Axes]]:
    figure, grid = _figure_grid(1, panels)
    return figure, grid[0]


def figure_groups(runs: Sequence[RunData]) -> list[tuple[str, list[RunData]]]:
    """
    The runs of one method (or ablation value) as ``marl plot`` groups them (``marl.plotting.group_runs``: by
    every hyperparameter but the seed), so that a figure never averages runs of other settings; one group,
    unlabelled, when they share their settings. The tables use all the runs.

    :param runs: The runs.
    :return: Each group's named settings (``""``, or e.g. ``"n_envs=8"``) and its runs.
    """
    by_folder = {run.eval_curve.folder: run for run in runs}
    groups = group_runs([run.eval_curve for run in runs])
    return [(group.settings_label, [by_folder[curve.folder] for curve in group.runs]) for group in groups]


def _markers(n: int) -> list[str | None]:
    """:return: The markers of ``n`` curves of one method: none for the first (the only one, usually)."""
    return [GROUP_MARKERS[i % len(GROUP_MARKERS)] for i in range(n)]


def _label(name: str, settings: str, n_runs: int | None = None) -> str:
    """:return: e.g. ``"QMIX+tree (3)"`` or ``"QMIX n_envs=8 (2)"``: the settings named where they differ."""
    label = f"{name} {settings}" if settings else name
    return label if n_runs is None else f"{label} ({n_runs})"


def _band(ax: Axes, curve: SeedCurve, label: str, color: Any, style: str, marker: str | None = None) -> None:
    ax.plot(curve.x, curve.mean, color=color, ls=style, marker=marker, label=label)
    ax.fill_between(curve.x, curve.mean - curve.std, curve.mean + curve.std, color=color, alpha=0.15)


def _finish_axes(ax: Axes, title: str, ylabel: str) -> None:
    ax.set_title(title)
    ax.set_xlabel("env steps")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)


def _palette(n: int) -> list[Any]:
    return [colormaps["viridis"](i / max(n - 1, 1)) for i in range(n)]


def main(argv: list[str] | None = None) -> int:
    """
    :param argv: Arguments (``sys.argv[1:]`` when omitted).
    :return: Exit status.
    """
    parser = argparse.ArgumentParser(description="Write the results report of a benchmarks/reproduce.py folder.")
    parser.add_argument("--results", required=True, help="results folder of benchmarks/reproduce.py")
    parser.add_argument("--out", default="docs/results.md", help="markdown file; figures go next to it")
    parser.add_argument("--partial", action="store_true", help="also use runs that have not finished")
    parser.add_argument("--scaling", help="include a benchmarks/scaling.py output folder (e.g. results/scaling)")
    args = parser.parse_args(argv)
    try:
        report = Report(Path(args.results), partial=args.partial)
        if not report.runs:
            raise ValueError(f"{args.results} has no {'evaluated' if args.partial else 'complete'} runs yet")
        data = report.write(Path(args.out), scaling=None if args.scaling is None else Path(args.scaling))
    except (ValueError, OSError) as error:
        print(f"report: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {args.out} and {Path(args.results) / REPORT_FILE} from {data['runs_used']} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
