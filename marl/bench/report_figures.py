"""
The report's figures (PNG, drawn headless): one panel per task or ablation, a seed-mean line and ± std band per
method, split where a method's runs differ in their hyperparameters.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from marl.bench.aggregate import PROMPT_ORDER, TRAIN_RETURN, RunData, SeedCurve, seed_curve
from marl.bench.plan import method_label
from marl.bench.profile import format_param_value
from marl.plotting import group_runs
from marl.run_folder import PROMPT_NONE

if TYPE_CHECKING:
    from marl.bench.report import Report

PROMPT_COLORS = {"tree": "tab:blue", "pool": "tab:orange", PROMPT_NONE: "tab:gray"}
ALGO_STYLES = ("-", "--", ":", "-.")
#: Markers of the second, third, ... curve of one method whose runs differ in their hyperparameters.
GROUP_MARKERS = (None, "o", "s", "^", "v", "D")
TITLE_WIDTH = 48  # characters per line of a panel title (a 5-inch panel)


def plot_methods(
    report: Report,
    path: Path,
    column: str | None,
    ylabel: str,
    title: str,
    prompted_only: bool = False,
    tasks: Sequence[str] | None = None,
) -> bool:
    """
    One panel per task, one line (seed mean) and band (± std) per method.

    :param path: PNG file.
    :param column: ``None`` for the evaluation return, else a ``progress.csv`` column.
    :param ylabel: Y axis label.
    :param title: Figure title.
    :param prompted_only: Leave out the plain learners (prompting diagnostics).
    :param tasks: The tasks to draw (default: all).
    :return: Whether anything was drawn (nothing is written otherwise).
    """
    tasks = report.profile.all_tasks if tasks is None else tasks
    figure, axes = _figure(len(tasks))
    drawn = False
    for ax, task in zip(axes, tasks):
        for index, algo in enumerate(report.profile.grid_of(task)[0]):
            for prompt in report.prompts_of(task):
                if prompted_only and prompt == PROMPT_NONE:
                    continue
                groups = figure_groups(report.method_runs(task, algo, prompt))
                for marker, (settings, runs) in zip(_markers(len(groups)), groups):
                    curve = seed_curve([r.eval_curve if column is None else r.column_curve(column) for r in runs])
                    if curve is not None:
                        label = _label(method_label(algo, prompt), settings, curve.n_runs)
                        style = ALGO_STYLES[index % len(ALGO_STYLES)]
                        _band(ax, curve, label, PROMPT_COLORS[prompt], style, marker)
                        drawn = True
        if column in (None, TRAIN_RETURN):
            ax.axhline(report.random[task]["mean"], color="black", lw=0.8, ls=":", label="random policy")
            if task in report.heuristic:
                ax.axhline(report.heuristic[task]["mean"], color="black", lw=0.8, ls="--", label="heuristic policy")
        _finish_axes(ax, task, ylabel)
    figure.suptitle(title)
    if drawn:
        figure.savefig(path, dpi=100)
    return drawn


def plot_collaborative(report: Report, path: Path) -> bool:
    """
    A panel per (algorithm, task): each prompted method's collaborative-controller return (solid, ± std) and
    its utility policy's at the same checkpoints (dashed), with the plain learner's evaluation curve.

    :return: Whether a figure was written.
    """
    algos, tasks = report.profile.algos, report.profile.tasks
    figure, grid = _figure_grid(len(algos), len(tasks))
    drawn = False
    for algo, row in zip(algos, grid):
        for task, ax in zip(tasks, row):
            plain_groups = figure_groups(report.method_runs(task, algo, PROMPT_NONE))
            for marker, (settings, runs) in zip(_markers(len(plain_groups)), plain_groups):
                plain = report.eval_curve(runs)
                if plain is not None:
                    label = _label(algo.upper(), settings)
                    ax.plot(plain.x, plain.mean, color=PROMPT_COLORS[PROMPT_NONE], ls=":", marker=marker, label=label)
            for prompt in sorted(set(report.profile.prompts) - {PROMPT_NONE}, key=PROMPT_ORDER.index):
                for settings, runs in figure_groups(report.method_runs(task, algo, prompt)):
                    collaborative = report.checkpoint_curve(runs, "collaborative")
                    utility = report.checkpoint_curve(runs, "utility")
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


def plot_ablations(report: Report, path: Path) -> bool:
    """:return: Whether a figure (one panel per ablation, one line per value) was written."""
    if not report.profile.ablations:
        return False
    figure, axes = _figure(len(report.profile.ablations))
    drawn = False
    for ax, ablation in zip(axes, report.profile.ablations):
        colors = iter(_palette(len(report.plan.ablations[ablation.name])))
        for value, ids in report.plan.ablations[ablation.name]:
            groups = figure_groups([report.runs[i] for i in ids if i in report.runs])
            color = next(colors)
            for marker, (settings, runs) in zip(_markers(len(groups)), groups):
                curve = report.eval_curve(runs)
                if curve is not None:
                    name = f"{ablation.param.split('.')[-1]}={format_param_value(value)}"
                    _band(ax, curve, _label(name, settings, curve.n_runs), color, "-", marker)
                    drawn = True
        _finish_axes(ax, textwrap.fill(ablation.title, TITLE_WIDTH), "greedy evaluation return")
    figure.suptitle("Ablations: greedy evaluation return")
    if drawn:
        figure.savefig(path, dpi=100)
    return drawn


def plot_scaling(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """
    Cost and memory against the number of agents (paper Fig. 5a), from ``benchmarks/scaling.py``'s rows.

    :param rows: Its rows that did not fail.
    :param path: PNG to write.
    """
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
    figure.savefig(path, dpi=100)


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
