"""
The report's tables and its "what came out" paragraphs, as markdown, each from a :class:`marl.bench.report.Report`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from marl.bench.aggregate import (
    PROMPT_ORDER,
    PROMPT_RATIO,
    first_step_reaching,
    mean_std,
    share_of_range,
    speedup,
    values_at,
)
from marl.bench.plan import method_label
from marl.bench.profile import format_param_value
from marl.run_folder import PROMPT_NONE

if TYPE_CHECKING:
    from marl.bench.report import Report

MODE_NAMES = {"tree": "tree", "pool": "pool", PROMPT_NONE: "plain"}
NOT_REACHED = "not reached"
NO_VALUE = "–"  # noqa: RUF001 (an en dash marks an empty cell)
TIMES = "×"  # noqa: RUF001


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


# ---- tables ----------------------------------------------------------------------------------------------


def return_table(report: Report, algo: str, column: str | None = None, only: Sequence[str] | None = None) -> str:
    """
    The paper's Table 1/2 layout for one algorithm: a row per (task, step), a column per prompt mode.

    :param algo: Algorithm.
    :param column: ``None`` for the greedy evaluation return, else a ``progress.csv`` column.
    :param only: Keep only these of its tasks (default: all).
    :return: Markdown.
    """
    tasks = [task for task in report.tasks_of(algo) if only is None or task in only]
    prompts = report.prompts_of(tasks[0])
    header = ["task", "steps", *(method_label(algo, p) for p in prompts)]
    rows = []
    for task in tasks:
        n_seeds = len(report.profile.grid_of(task)[2])
        for step in report.profile.report_steps:
            cells, counts = [], []
            for prompt in prompts:
                runs = report.method_runs(task, algo, prompt)
                curves = [r.eval_curve if column is None else r.column_curve(column) for r in runs]
                values = values_at([c for c in curves if c is not None], step)
                cells.append(mean_std(values))
                counts.append(len(values))
            texts = bold_best(cells)
            texts = [t if n in (0, n_seeds) else f"{t} (n={n})" for t, n in zip(texts, counts)]
            rows.append([task, format_steps(step), *texts])
    return markdown_table(header, rows)


def reference_table(report: Report) -> tuple[str, list[dict[str, Any]]]:
    """
    The final evaluation return of each method on the tasks that have a heuristic, and how far it is from the
    random policy's return to the heuristic's.

    :return: Markdown (empty when no task has a heuristic) and rows.
    """
    prompts = sorted({p for task in report.heuristic for p in report.prompts_of(task)}, key=PROMPT_ORDER.index)
    rows, lines = [], []
    for task in (t for t in report.profile.all_tasks if t in report.heuristic):
        random_return, heuristic_return = report.random[task]["mean"], report.heuristic[task]["mean"]
        for algo in report.profile.grid_of(task)[0]:
            row: dict[str, Any] = {"task": task, "algo": algo, "random": random_return, "heuristic": heuristic_return}
            row["final"], row["share"], row["largest_fall"] = {}, {}, {}
            cells = [task, algo.upper(), f"{random_return:.2f}", f"{heuristic_return:.2f}"]
            for prompt in prompts:
                final = _final(report, task, algo, prompt) if prompt in report.prompts_of(task) else None
                share = None if final is None else share_of_range(final[0], random_return, heuristic_return)
                fall = None if final is None else _largest_fall(report, task, algo, prompt)
                row["final"][prompt], row["share"][prompt], row["largest_fall"][prompt] = final, share, fall
                brackets = [] if share is None else [f"{share:.0%}"]
                brackets += [] if share is None or fall is None else [f"fall {fall:.0%}"]
                cells.append(format_mean_std(final) + (f" ({'; '.join(brackets)})" if brackets else ""))
            rows.append(row)
            lines.append(cells)
    if not rows:
        return "", rows
    header = ["task", "algo", "random", "heuristic", *(f"{MODE_NAMES[p]} final" for p in prompts)]
    return markdown_table(header, lines), rows


def threshold_rows(report: Report) -> list[dict[str, Any]]:
    """
    :return: Per (task, algo): random and plain-final returns, the target, steps per mode (only the modes with
        runs: a mode without any is absent, not "not reached"), speed-ups.
    """
    rows = []
    for task in report.profile.all_tasks:
        for algo in report.profile.grid_of(task)[0]:
            plain = report.eval_curve(report.method_runs(task, algo, PROMPT_NONE))
            target = report.threshold(task, algo)
            row: dict[str, Any] = {"task": task, "algo": algo, "random": report.random[task]["mean"]}
            row["plain_final"] = None if plain is None else float(plain.mean[-1])
            row["plain_final_std"] = None if plain is None else float(plain.std[-1])
            row["threshold"] = target
            row["steps"], row["speedup"] = {}, {}
            for prompt in report.prompts_of(task):
                curve = report.eval_curve(report.method_runs(task, algo, prompt))
                if curve is not None:
                    row["steps"][prompt] = None if target is None else first_step_reaching(curve, target)
            for prompt in row["steps"]:
                if prompt != PROMPT_NONE:
                    row["speedup"][prompt] = speedup(row["steps"].get(PROMPT_NONE), row["steps"][prompt])
            rows.append(row)
    return rows


def threshold_table(report: Report, rows: Sequence[dict[str, Any]]) -> str:
    """:return: Markdown of :meth:`threshold_rows`."""
    prompts = sorted({p for task in report.profile.all_tasks for p in report.prompts_of(task)}, key=PROMPT_ORDER.index)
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


def wall_table(report: Report) -> tuple[str, list[dict[str, Any]]]:
    """
    :return: Markdown and rows of wall-clock and CPU seconds per 1k steps, prompted / plain ratios, and, where
        ``runs.csv`` records it, the peak memory of a run's processes (mean ± std over seeds); where some run
        flushed subnormal floats (``marl bench --flush-denormals``), how many of each method's did.
    """
    rows, lines = [], []
    with_memory = any(run.peak_rss_mb is not None for run in report.runs.values())
    with_flushing = any(run.flushed_denormals for run in report.runs.values())
    for task, algo, prompt in report.methods:
        row: dict[str, Any] = {"task": task, "algo": algo, "prompt": prompt}
        cells = [task, method_label(algo, prompt)]
        runs = report.method_runs(task, algo, prompt)
        for kind, cpu in (("wall", False), ("cpu", True)):
            cost = report.seconds_per_1k(runs, cpu)
            plain = report.seconds_per_1k(report.method_runs(task, algo, PROMPT_NONE), cpu)
            ratio = None if cost is None or plain is None or prompt == PROMPT_NONE else cost[0] / plain[0]
            row[f"{kind}_s_per_1k"], row[f"{kind}_overhead"] = cost, ratio
            cells += [format_mean_std(cost), format_ratio(ratio)]
        if with_memory:
            row["peak_rss_mb"] = mean_std(np.array([r.peak_rss_mb for r in runs if r.peak_rss_mb is not None]))
            cells.append(format_mean_std(row["peak_rss_mb"], digits=0))
        if with_flushing:
            row["flushed_denormals"] = sum(run.flushed_denormals for run in runs)
            cells.append(f"{row['flushed_denormals']} of {len(runs)}")
        rows.append(row)
        lines.append(cells)
    header = ["task", "method", "wall-clock s / 1k steps", "overhead (wall)", "CPU s / 1k steps", "overhead (CPU)"]
    header += ["peak memory (MB)"] if with_memory else []
    header += ["runs with flushed denormals"] if with_flushing else []
    return markdown_table(header, lines), rows


def diagnostics_table(report: Report) -> tuple[str, list[dict[str, Any]]]:
    """:return: Markdown and rows of the prompting diagnostics per prompted method."""
    rows, lines = [], []
    for task, algo, prompt in report.methods:
        if prompt == PROMPT_NONE:
            continue
        runs = report.method_runs(task, algo, prompt)
        row: dict[str, Any] = {"task": task, "algo": algo, "prompt": prompt}
        row["ratio_mean"] = report.diagnostic(runs, PROMPT_RATIO, "mean")
        row["ratio_final"] = report.diagnostic(runs, PROMPT_RATIO, "final")
        ratio_curves = [curve for curve in (run.column_curve(PROMPT_RATIO) for run in runs) if curve is not None]
        row["ratio_at"] = {step: mean_std(values_at(ratio_curves, step)) for step in report.profile.report_steps}
        row["relay_step"] = report.diagnostic(runs, "prompt/relay_step", "mean")
        row["tree_nodes"] = report.diagnostic(runs, "prompt/tree_nodes", "final")
        row["predictor_acc"] = report.diagnostic(runs, "prompt/predictor_acc", "final")
        rows.append(row)
        lines.append(
            [
                task,
                method_label(algo, prompt),
                format_mean_std(row["ratio_mean"], 3),
                *(format_mean_std(ratio, 3) for ratio in row["ratio_at"].values()),
                format_mean_std(row["ratio_final"], 3),
                format_mean_std(row["relay_step"], 1),
                format_mean_std(row["tree_nodes"], 0),
                format_mean_std(row["predictor_acc"], 3),
            ]
        )
    header = ["task", "method", "prompted-step ratio (mean)"]
    header += [f"@ {format_steps(step)}" for step in report.profile.report_steps]
    header += ["(final)", "relay step", "nodes (final)", "predictor acc (final)"]
    return markdown_table(header, lines), rows


def ablation_section(report: Report, name: str) -> tuple[str, list[dict[str, Any]]]:
    """
    :return: Markdown and rows of one ablation: a row per value, returns at the report steps, the prompting
        diagnostics and the CPU seconds per 1k steps (``runs.csv``; none for runs copied in from another set).
    """
    ablation = next(a for a in report.profile.ablations if a.name == name)
    target = report.threshold(ablation.task, ablation.algo)
    columns: list[list[tuple[float, float] | None]] = [[] for _ in report.profile.report_steps]
    rows = []
    for value, ids in report.plan.ablations[name]:
        runs = [report.runs[i] for i in ids if i in report.runs]
        curve = report.eval_curve(runs)
        for column, step in zip(columns, report.profile.report_steps):
            column.append(mean_std(values_at([r.eval_curve for r in runs], step)))
        rows.append(
            {
                "value": value,
                "runs": len(runs),
                "steps_to_threshold": None if curve is None or target is None else first_step_reaching(curve, target),
                "ratio_mean": report.diagnostic(runs, PROMPT_RATIO, "mean"),
                "tree_nodes": report.diagnostic(runs, "prompt/tree_nodes", "final"),
                "cpu_s_per_1k": report.seconds_per_1k(runs, cpu=True),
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
        cells.append(format_mean_std(row["cpu_s_per_1k"]))
        lines.append(cells)
    header = ["setting", "seeds", *(f"eval @ {format_steps(s)}" for s in report.profile.report_steps)]
    header += ["steps to threshold", "prompted-step ratio", "tree nodes", "CPU s / 1k steps"]
    what = f"{method_label(ablation.algo, ablation.prompt)} on {ablation.task}"
    goal = NO_VALUE if target is None else f"{target:.2f}"
    text = f"### {ablation.title}\n\n{what}; threshold {goal} (as in the steps-to-threshold table).\n\n"
    return text + markdown_table(header, lines), rows


def collaborative_table(report: Report) -> tuple[str, list[dict[str, Any]]]:
    """:return: Markdown and rows: per prompted method, both controllers' returns at each checkpoint."""
    rows, lines = [], []
    steps: list[float] = []
    for task, algo, prompt in report.methods:
        runs = report.method_runs(task, algo, prompt)
        curves = {key: report.checkpoint_curve(runs, key) for key in ("collaborative", "utility", "prompted_ratio")}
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
            collaborative, utility = (values[key].get(step) for key in ("collaborative", "utility"))
            cells.append(
                NO_VALUE if collaborative is None or utility is None else f"{collaborative[0]:.2f} ({utility[0]:.2f})"
            )
        cells.append(f"{row['prompted_ratio']['mean'][-1]:.2f}")
        lines.append(cells)
    header = ["task", "method", *(f"@ {format_steps(step)}" for step in steps), "prompted-step ratio (last)"]
    return markdown_table(header, lines), rows


def findings(report: Report, threshold_rows: Sequence[dict[str, Any]], diagnostics: Sequence[dict[str, Any]]) -> str:
    """:return: The "what came out" paragraphs, generated from the numbers only."""
    budget = format_steps(report.profile.budget)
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
            end = _final(report, task, algo, prompt), _final(report, task, algo, PROMPT_NONE)
            if end[0] is not None and end[1] is not None:
                diff = end[0][0] - end[1][0]
                spread = math.hypot(end[0][1], end[1][1])
                seeds = min(len(report.method_runs(task, algo, p)) for p in (prompt, PROMPT_NONE))
                size = "within" if abs(diff) <= spread else "beyond"
                # One seed has no spread: "beyond" would claim more than one run can show.
                reading = f"{size} the seeds' spread" if seeds > 1 else "one seed: no spread to compare"
                parts[-1] += f"; at {budget} {end[0][0]:.2f} vs {end[1][0]:.2f} ({diff:+.2f}, {reading})"
            diag = next((d for d in diagnostics if (d["task"], d["algo"], d["prompt"]) == (task, algo, prompt)), None)
            if diag is not None and diag["ratio_mean"] is not None:
                parts[-1] += f", prompted-step ratio {diag['ratio_mean'][0]:.3f}"
                if diag["tree_nodes"] is not None:
                    parts[-1] += f", {diag['tree_nodes'][0]:.0f} nodes"
                if diag["predictor_acc"] is not None:
                    parts[-1] += f", predictor accuracy {diag['predictor_acc'][0]:.2f}"
        waiting = [method_label(algo, p) for p in report.prompts_of(task) if p not in row["steps"]]
        parts += [f"{label}: no complete runs yet" for label in waiting]
        lines.append("; ".join(parts) + ".")
    if not_helped:
        lines.append(
            f"- Prompting did **not** reach the threshold sooner than the plain learner for: {', '.join(not_helped)}."
        )
    elif compared:
        lines.append("- Every prompted method compared reached the threshold sooner than its plain learner.")
    return "\n".join(lines)


def _largest_fall(report: Report, task: str, algo: str, prompt: str) -> float | None:
    """
    :return: The largest drop, over the seeds in the method's final mean, of a seed's final evaluation return
        below its own best evaluation up to then, as a share of the range from the random policy's return to the
        heuristic's (0: no seed ends below its best; ``None`` where the heuristic is not above random).
    """
    span = report.heuristic[task]["mean"] - report.random[task]["mean"]
    budget = report.profile.budget
    falls = []
    for run in report.method_runs(task, algo, prompt):
        curve = run.eval_curve
        final = values_at([curve], budget)  # the seeds and steps _final uses
        if len(final):
            falls.append(float(curve.returns[curve.x <= budget].max() - final[0]))
    return None if span <= 0 or not falls else max(falls) / span


def _final(report: Report, task: str, algo: str, prompt: str) -> tuple[float, float] | None:
    runs = report.method_runs(task, algo, prompt)
    return mean_std(values_at([r.eval_curve for r in runs], report.profile.budget))
