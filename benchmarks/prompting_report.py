"""
"What makes prompting pay": one row per hypothesis of a prompting results set.

Rows: the plain learner, every ablation value of the profile (each one option of ours against the paper
preset, or the tuned-plain row), and the oracle runs of ``benchmarks/oracle_prompting.py`` when the results
folder has them. Columns: steps to threshold of the seed-mean curve and, over the seeds, of each seed's own
curve (mean ± std of the seeds that reach it, and how many do), evaluation returns at the profile's report
steps, the prompted-step ratio, the return of the training episodes that started under the predictor, and
the plain learner's epsilon-greedy training return over the same steps. The threshold is the report's: 90 %
of the way from the random policy to the plain learner's final seed-mean return.

::

    python benchmarks/prompting_report.py --results results/prompting --out results/prompting/prompting_screen.md
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from marl.bench.aggregate import (
    PROMPT_RATIO,
    TRAIN_RETURN,
    RunData,
    first_step_reaching,
    mean_std,
    seed_curve,
    values_at,
)
from marl.bench.profile import format_param_value
from marl.bench.report import Report
from marl.bench.report_tables import NO_VALUE, format_mean_std, format_steps, markdown_table
from marl.plotting import RunCurve
from marl.run_folder import PROMPT_NONE, read_evaluations, read_progress, read_run_config

PROMPTED_RETURN = "prompt/prompted_return"
HELD_OUT_FILE = "predictor_held_out.json"  # written by predictor_held_out.py


def oracle_runs(results: Path, variant: str = "") -> list[RunData]:
    """:return: The complete oracle runs under ``<results>/oracle/[<variant>/]seed*`` as report runs (no plan)."""
    runs = []
    for folder in sorted((results / "oracle" / variant).glob("seed*/*/*/model.zip")):
        folder = folder.parent
        evaluations = read_evaluations(folder)
        if evaluations is None:
            continue
        config = read_run_config(folder)
        curve = RunCurve(folder, config, evaluations.timesteps.astype(float), evaluations.results.mean(axis=1))
        runs.append(RunData(None, curve, read_progress(folder), None, None, 0, True))  # type: ignore[arg-type]
    return runs


def seed_steps(runs: Sequence[RunData], target: float) -> tuple[tuple[float, float] | None, int]:
    """:return: Mean ± std of each seed's first step at or above ``target`` (seeds that reach it), and their count."""
    steps = []
    for run in runs:
        reached = np.flatnonzero(run.eval_curve.returns >= target)
        if len(reached):
            steps.append(run.eval_curve.x[reached[0]])
    return mean_std(np.array(steps)), len(steps)


def held_out_scores(results: Path) -> dict[str, dict[str, float]]:
    """:return: ``predictor_held_out.py``'s scores by run folder (relative to ``results``), empty if not run."""
    path = results / HELD_OUT_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def held_out_accuracy(
    runs: Sequence[RunData], results: Path, scores: dict[str, dict[str, float]]
) -> tuple[float, float] | None:
    """:return: Mean ± std over the runs of their predictor's action accuracy on held-out good routes, if scored."""
    values = []
    for run in runs:
        key = str(Path(run.eval_curve.folder).resolve().relative_to(results.resolve()))
        if key in scores:
            values.append(scores[key]["action_accuracy"])
    return mean_std(np.array(values))


def row_of(
    name: str,
    runs: Sequence[RunData],
    report: Report,
    target: float | None,
    scores: dict[str, dict[str, float]],
) -> dict[str, Any]:
    """:return: The table's figures for one hypothesis (``scores``: :func:`held_out_scores`)."""
    steps = report.profile.report_steps
    curve = seed_curve([run.eval_curve for run in runs])
    mean_curve_steps = None if curve is None or target is None else first_step_reaching(curve, target)
    per_seed, reached = seed_steps(runs, target) if target is not None else (None, 0)
    return {
        "name": name,
        "seeds": len(runs),
        "steps_to_threshold": mean_curve_steps,
        "seed_steps": per_seed,
        "seeds_reaching": reached,
        "returns": {int(s): mean_std(values_at([r.eval_curve for r in runs], s)) for s in steps},
        "ratio": report.diagnostic(runs, PROMPT_RATIO, "mean"),
        "prompted_return": report.diagnostic(runs, PROMPTED_RETURN, "mean"),
        "train_return": report.diagnostic(runs, TRAIN_RETURN, "mean"),
        "predictor_acc": report.diagnostic(runs, "prompt/predictor_acc", "final"),
        "held_out_acc": held_out_accuracy(runs, report.results, scores),
        "curve": None if curve is None else curve.to_dict(),
    }


def hypothesis_rows(report: Report) -> tuple[list[dict[str, Any]], float | None, str, str]:
    """:return: The rows, the threshold, and the task and algorithm they are about."""
    ablations, results = report.profile.ablations, report.results
    task, algo = ablations[0].task, ablations[0].algo
    target = report.threshold(task, algo)
    scores = held_out_scores(results)
    plain = report.method_runs(task, algo, PROMPT_NONE)
    rows = [row_of(f"{algo.upper()} (plain)", plain, report, target, scores)]
    seen: set[tuple[str, ...]] = {tuple(run.spec.run_id for run in plain)}
    for prompt in report.prompts_of(task):
        runs = report.method_runs(task, algo, prompt)
        if prompt != PROMPT_NONE and runs:
            rows.append(row_of(f"{algo.upper()}+{prompt} (paper preset)", runs, report, target, scores))
            seen.add(tuple(run.spec.run_id for run in runs))
    for ablation in ablations:
        for value, ids in report.plan.ablations[ablation.name]:
            runs = [report.runs[i] for i in ids if i in report.runs]
            key = tuple(run.spec.run_id for run in runs)
            label = f"{ablation.prompt} {ablation.param.split('.')[-1]}={format_param_value(value)}"
            if key in seen or not runs:
                continue  # the paper preset's runs, shared by every ablation, are listed once
            seen.add(key)
            rows.append(row_of(label, runs, report, target, scores))
    oracle = oracle_runs(results)
    if oracle:
        rows.append(row_of("oracle tree (routes of a trained plain QMIX)", oracle, report, target, scores))
    # Variant folders sit beside the paper preset's seed folders and the trained source.
    variants = (p.name for p in (results / "oracle").glob("*") if p.is_dir() and p.name != "source")
    for variant in sorted(v for v in variants if not v.startswith("seed")):
        runs = oracle_runs(results, variant)
        if runs:
            rows.append(row_of(f"oracle tree, {variant}", runs, report, target, scores))
    return rows, target, task, algo


def table(rows: Sequence[dict[str, Any]], steps: Sequence[int]) -> str:
    """:return: The markdown table."""
    header = ["hypothesis", "seeds", "steps to threshold (seed mean)", "per seed (reached)"]
    header += [f"eval @ {format_steps(s)}" for s in steps]
    header += ["prompted-step ratio", "prompted-episode return", "training-episode return (all)"]
    header += ["predictor acc (its routes)", "predictor acc (held-out good routes)"]
    lines = []
    for row in rows:
        cells = [row["name"], str(row["seeds"]), format_steps(row["steps_to_threshold"])]
        cells.append(f"{format_mean_std(row['seed_steps'], 0)} ({row['seeds_reaching']}/{row['seeds']})")
        cells += [format_mean_std(row["returns"][int(s)], 1) for s in steps]
        cells += [format_mean_std(row["ratio"], 3), format_mean_std(row["prompted_return"], 1)]
        cells.append(format_mean_std(row["train_return"], 1))
        cells += [format_mean_std(row["predictor_acc"], 3), format_mean_std(row["held_out_acc"], 3)]
        lines.append(cells)
    return markdown_table(header, lines)


def plot(rows: Sequence[dict[str, Any]], target: float | None, path: Path, title: str) -> None:
    """Draw every hypothesis's seed-mean evaluation curve (± std) in one panel."""
    figure = Figure(figsize=(9, 5.5))
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    for row in rows:
        curve = row["curve"]
        if curve is None:
            continue
        x, mean, std = (np.asarray(curve[k]) for k in ("x", "mean", "std"))
        width = 2.5 if "plain" in row["name"] or "oracle" in row["name"] else 1.2
        (line,) = axes.plot(x, mean, label=row["name"], linewidth=width)
        axes.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.08)
    if target is not None:
        axes.axhline(target, color="black", linestyle=":", linewidth=1, label=f"threshold {target:.1f}")
    axes.set_xlabel("env steps")
    axes.set_ylabel("greedy evaluation return (20 episodes)")
    axes.set_title(title)
    axes.legend(fontsize=7, loc="lower right")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True, help="markdown file (a PNG and a JSON beside it)")
    parser.add_argument("--partial", action="store_true", help="also use runs that have not finished")
    args = parser.parse_args(argv)
    report = Report(args.results, partial=args.partial)
    rows, target, task, algo = hypothesis_rows(report)
    steps = report.profile.report_steps
    goal = NO_VALUE if target is None else f"{target:.2f}"
    seeds = sorted({s for a in report.profile.ablations for s in a.seeds})
    title = f"{algo.upper()} on {task}, seeds {seeds}: what makes prompting pay"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    figure = args.out.with_suffix(".png")
    plot(rows, target, figure, title)
    text = [
        f"## {title}\n",
        f"Results `{args.results}` (profile `{report.profile.name}`, {report.profile.budget} env steps, "
        f"{report.profile.eval_episodes} greedy evaluation episodes every {report.profile.eval_freq} steps); "
        f"threshold {goal} = 90 % of the way from the random policy "
        f"({report.random[task]['mean']:.2f}) to plain {algo.upper()}'s final seed-mean return.\n",
        table(rows, steps),
        f"\n![curves]({figure.name})\n",
    ]
    args.out.write_text("\n".join(text))
    args.out.with_suffix(".json").write_text(json.dumps({"threshold": target, "rows": rows}, indent=1))
    print(f"wrote {args.out}, {figure} from {sum(r['seeds'] for r in rows)} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
