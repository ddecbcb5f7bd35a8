"""
What the report reads and computes from a results folder: each run's evaluations, progress log and process
times, the uniform-random and heuristic policies' returns per task, and the seed statistics (mean ± std curves,
values at fixed steps, steps to threshold).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from marl.bench.plan import Plan, RunSpec
from marl.bench.records import read_run_rows
from marl.bench.run_state import find_run_folder, is_complete
from marl.callbacks import EVAL_SEED_OFFSET
from marl.plotting import RunCurve, aggregate
from marl.reference_eval import has_heuristic, heuristic_returns, random_returns
from marl.run_folder import PROMPT_NONE, TIMESTEPS_COLUMN, read_evaluations, read_progress, read_run_config
from sb3_ctx.common.files import write_atomically

RANDOM_FILE = "random_policy.json"
HEURISTIC_FILE = "heuristic_policy.json"
#: What ``benchmarks/collaborative.py`` writes into a results folder: the collaborative controller's returns.
COLLABORATIVE_FILE = "collaborative.json"
THRESHOLD_FRACTION = 0.9  # 90 % of the way from random to the plain learner's final return
TRAIN_RETURN = "rollout/ep_rew_mean"
WIN_RATE = "eval/win_rate"  # logged beside the evaluation return where a task reports wins (SMAX)
PROMPT_RATIO = "prompt/ratio"
PROMPT_ORDER = ("tree", "pool", PROMPT_NONE)  # the paper's column order: (T), (P), plain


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
    :param peak_rss_mb: The highest peak resident memory of its processes (MiB), ``None`` when not recorded.
    :param flushed_denormals: Whether any of its processes (one that kept no steps too) ran with
        ``--flush-denormals``.
    """

    spec: RunSpec
    eval_curve: RunCurve
    progress: dict[str, np.ndarray]
    wall_s: float | None
    cpu_s: float | None
    steps_trained: int
    complete: bool
    peak_rss_mb: float | None = None
    flushed_denormals: bool = False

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
    peak: dict[str, float] = {}
    flushed: set[str] = set()
    for row in read_run_rows(results):
        run_id, trained = row["run_id"], int(row["end_step"]) - int(row["start_step"])
        if row.get("flush_denormals") == "1":
            flushed.add(run_id)
        if trained <= 0:
            # An attempt that kept no steps (killed before its first checkpoint, then run again from the
            # start) is not part of what the run's steps cost.
            continue
        wall[run_id] = wall.get(run_id, 0.0) + float(row["wall_s"])
        # A row without CPU time (an older runs.csv) leaves the run's CPU time unknown.
        previous = cpu.get(run_id, 0.0)
        cpu[run_id] = None if previous is None or not row.get("cpu_s") else previous + float(row["cpu_s"])
        steps[run_id] = steps.get(run_id, 0) + trained
        if row.get("peak_rss_mb"):  # absent from an older runs.csv
            peak[run_id] = max(peak.get(run_id, 0.0), float(row["peak_rss_mb"]))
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
        cost = (wall.get(i), cpu.get(i), steps.get(i, 0))
        runs[i] = RunData(spec, curve, progress, *cost, complete, peak.get(i), flushed_denormals=i in flushed)
    return runs


# ---- the reference policies ------------------------------------------------------------------------------


def random_baselines(results: Path, tasks: Sequence[str], episodes: int) -> dict[str, dict[str, float]]:
    """
    The random policy's return per task, measured once and cached in ``<results>/random_policy.json``.

    :param results: The results folder.
    :param tasks: Tasks.
    :param episodes: Episodes per task (a cached entry with another count is measured again).
    :return: Task to ``{"mean", "std", "episodes", "seed"}``.
    """
    return cached_returns(results / RANDOM_FILE, tasks, episodes, random_returns)


def heuristic_baselines(results: Path, tasks: Sequence[str], episodes: int) -> dict[str, dict[str, float]]:
    """
    The heuristic policy's return per task whose family has one, on the random policy's episodes, measured once
    and cached in ``<results>/heuristic_policy.json``.

    :param results: The results folder.
    :param tasks: Tasks (those without a heuristic are left out).
    :param episodes: Episodes per task.
    :return: Task to ``{"mean", "std", "episodes", "seed"}``, for the tasks with a heuristic.
    """
    return cached_returns(results / HEURISTIC_FILE, [t for t in tasks if has_heuristic(t)], episodes, heuristic_returns)


def cached_returns(
    path: Path, tasks: Sequence[str], episodes: int, play: Callable[[str, int, int], np.ndarray]
) -> dict[str, dict[str, float]]:
    """
    A policy's mean ± std return per task, each played once (seeds ``EVAL_SEED_OFFSET, ...``) and cached.

    :param path: The JSON cache.
    :param tasks: Tasks.
    :param episodes: Episodes per task (a cached entry with another count is measured again).
    :param play: ``play(task, episodes, seed)``: the team return of each episode.
    :return: Task to ``{"mean", "std", "episodes", "seed"}``.
    """
    cache = json.loads(path.read_text()) if path.is_file() else {}
    changed = False
    for task in tasks:
        if cache.get(task, {}).get("episodes") != episodes:
            returns = play(task, episodes, EVAL_SEED_OFFSET)
            cache[task] = {"mean": returns.mean(), "std": returns.std(), "episodes": episodes}
            cache[task]["seed"] = EVAL_SEED_OFFSET
            changed = True
    if changed:
        text = json.dumps(cache, indent=1) + "\n"
        write_atomically(path, lambda handle: handle.write(text.encode()))
    return {task: cache[task] for task in tasks}


def share_of_range(value: float, random_return: float, heuristic_return: float) -> float | None:
    """
    :return: How far ``value`` is from the random policy's return to the heuristic's (0: random, 1: the
        heuristic), ``None`` where the heuristic is not above random.
    """
    span = heuristic_return - random_return
    return None if span <= 0 else (value - random_return) / span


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

    A run that stopped short of ``step`` (``--partial``: still running) has no value there: its curve must reach
    within one evaluation interval of ``step`` (the spacing of its last two points, or its first point's step
    when it has one), so its last point is not carried forward to steps it has not played.

    :param curves: One curve per seed.
    :param step: Env steps.
    :return: ``[n]`` values of the runs that have a point by then and have reached it.
    """
    values = []
    for curve in curves:
        before = np.flatnonzero(curve.x <= step)
        if not len(before):
            continue
        interval = curve.x[-1] - curve.x[-2] if len(curve.x) > 1 else curve.x[0]
        if step - curve.x[-1] < interval:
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
