"""
The report section "Against the paper's own baseline": the ``paper-era`` grid (pymarl's
``qmix_beta``/``iql_beta`` settings) against the thresholds of today's plain learners (the ``quick`` grid).

::

    python benchmarks/paper_era_report.py --results results/paper-era --today results/quick --out paper_era.md

For every method of the paper-era grid (its main grid, the preset ``ours`` and the 2-layer-hypernetwork QMIX) and
task: the seed-mean greedy evaluation return at the paper's Table 1 columns (5k / 50k / 300k) and at its best
point, and the first step at which the seed mean reaches today's plain threshold (90 % of the way from the random
policy to today's plain learner's final return at 50k, as ``marl report`` defines it), with the speed-up over the
paper-era plain learner and over today's. Also the prompted-step ratio over training (``prompt/ratio``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from marl.bench.aggregate import (
    RunData,
    SeedCurve,
    first_step_reaching,
    load_runs,
    random_baselines,
    seed_curve,
    threshold_return,
)
from marl.bench.plan import Plan, load_plan, method_key
from marl.run_folder import PROMPT_NONE

TABLE_STEPS = (5_000, 50_000, 300_000)
DASH, TIMES = "\u2013", "\u00d7"  # as marl report writes them
RATIO_COLUMN = "prompt/ratio"
#: ``(task, algo, method label)``, e.g. ``("spread-3", "qmix", "tree (ours)")``.
Method = tuple[str, str, str]


def complete_curve(runs: dict[str, RunData], run_ids: list[str]) -> SeedCurve | None:
    """:return: The seed-mean evaluation curve of these runs, or ``None`` unless every one is complete."""
    if not all(run_id in runs for run_id in run_ids):
        return None
    return seed_curve([runs[run_id].eval_curve for run_id in run_ids])


def prompted_ratio(runs: dict[str, RunData], run_ids: list[str]) -> float | None:
    """:return: The mean over seeds of the mean logged prompted-step ratio over training (None if unlogged)."""
    curves = [runs[run_id].column_curve(RATIO_COLUMN) for run_id in run_ids]
    ratios = [float(curve.returns.mean()) for curve in curves if curve is not None]
    return float(np.mean(ratios)) if ratios else None


def today_thresholds(today: Path) -> dict[tuple[str, str], tuple[float | None, float | None, int]]:
    """
    :return: ``(task, algo)`` to today's plain threshold (``marl report``'s rule, :func:`threshold_return`:
        ``None`` when the plain learner does not beat random by more than its seeds' spread), the step today's
        plain learner reaches it and that grid's budget.
    """
    plan = load_plan(today)
    runs = load_runs(today, plan)
    random = random_baselines(today, plan.profile.all_tasks, plan.profile.random_episodes)
    out = {}
    for key, run_ids in plan.methods.items():
        task, algo, prompt = key.split("/")
        if prompt != PROMPT_NONE:
            continue
        curve = complete_curve(runs, run_ids)
        if curve is None:
            raise FileNotFoundError(f"{today}: the plain {algo} runs on {task} are not all complete")
        threshold = threshold_return(float(random[task]["mean"]), float(curve.mean[-1]), float(curve.std[-1]))
        reached = None if threshold is None else first_step_reaching(curve, threshold)
        out[task, algo] = (threshold, reached, plan.profile.budget)
    return out


def paper_era_methods(plan: Plan) -> dict[Method, list[str]]:
    """:return: Each method to its run ids: the main grid, then the ablation variants that are not its runs."""
    methods: dict[Method, list[str]] = {}
    for task in plan.profile.tasks:
        for algo in plan.profile.algos:
            for prompt in plan.profile.prompts:
                label = "plain" if prompt == PROMPT_NONE else f"{prompt} (paper)"
                methods[task, algo, label] = plan.methods[method_key(task, algo, prompt)]
    for name, variants in plan.ablations.items():
        for value, run_ids in variants:
            spec = plan.run(run_ids[0])
            if name.startswith("ours") and value == "ours":
                label = "tree (ours)"
            elif name.startswith("hypernet") and value == 2:
                label = ("plain" if spec.prompt == PROMPT_NONE else "tree (paper)") + ", 2-layer hypernet"
            else:
                continue  # the main grid's own runs
            methods[spec.task, spec.algo, label] = run_ids
    return methods


def _steps(value: float | None) -> str:
    return "not reached" if value is None else f"{value / 1000:g}k"


def _ratio(numerator: float | None, denominator: float | None, budget: int) -> str:
    """:return: ``numerator / denominator`` steps; ``> budget / denominator`` if the numerator never reached it."""
    if denominator is None:
        return DASH
    if numerator is None:
        return f"> {budget / denominator:.2f}{TIMES} (never within {budget / 1000:g}k)"
    return f"{numerator / denominator:.2f}{TIMES}"


def section(results: Path, today: Path) -> str:
    """:return: The markdown of the section (a method whose runs are not all there says so)."""
    plan = load_plan(results)
    profile = plan.profile
    runs = load_runs(results, plan)
    thresholds = today_thresholds(today)
    methods = paper_era_methods(plan)
    curves = {method: complete_curve(runs, run_ids) for method, run_ids in methods.items()}
    header = (
        "| task | algo | method | 5k | 50k | 300k | best (step) | steps to today's threshold | speed-up vs paper-era "
        "plain | vs today's plain | prompted-step ratio |\n|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for (task, algo, label), curve in curves.items():
        if curve is None:
            rows.append(f"| {task} | {algo.upper()} | {label} | runs not complete |||||||| ")
            continue
        if (task, algo) not in thresholds:
            raise ValueError(f"{today} has no plain {algo} runs on {task}, whose threshold this section uses")
        threshold, today_steps, today_budget = thresholds[task, algo]
        best = int(np.argmax(curve.mean))
        at = {int(s): float(v) for s, v in zip(curve.x, curve.mean)}
        cells = [f"{at[s]:.1f}" if s in at else DASH for s in TABLE_STEPS]
        cells.append(f"{curve.mean[best]:.1f} ({curve.x[best] / 1000:g}k)")
        if threshold is None:
            cells += ["no threshold (today's plain learner is not clearly above random)", DASH, DASH]
        else:
            reached = first_step_reaching(curve, threshold)
            cells.append(f"{_steps(reached)} (threshold {threshold:.1f})")
            # A variant's prompted rows compare with the same variant's plain row (its runs must be complete).
            variant = label.partition(", ")[2]
            plain = curves.get((task, algo, "plain" + (f", {variant}" if variant else "")))
            if label.startswith("plain") or plain is None:
                cells.append(DASH)
            else:
                cells.append(_ratio(first_step_reaching(plain, threshold), reached, profile.budget))
            cells.append(_ratio(today_steps, reached, today_budget))
        ratio = prompted_ratio(runs, methods[task, algo, label])
        cells.append(DASH if ratio is None else f"{ratio:.2f}")
        rows.append(f"| {task} | {algo.upper()} | {label} | " + " | ".join(cells) + " |")
    seeds = sorted({spec.seed for spec in plan.runs})
    return (
        f"Seed-mean greedy evaluation return (seeds {', '.join(map(str, seeds))}; {profile.eval_episodes} episodes "
        f"every {profile.eval_freq / 1000:g}k steps) of the `{profile.name}` grid; the threshold is today's "
        f"plain learner's (the `{today.name}` grid's: 90 % of the way from random to its final return).\n\n"
        + header
        + "\n".join(rows)
        + "\n"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="results/paper-era", help="the paper-era results folder")
    parser.add_argument("--today", default="results/quick", help="the results folder of today's plain learners")
    parser.add_argument("--out", help="markdown file (default: print)")
    args = parser.parse_args(argv)
    text = section(Path(args.results), Path(args.today))
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
