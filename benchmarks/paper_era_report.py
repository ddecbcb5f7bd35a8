"""
The report section "Against the paper's own baseline" (issue 14): the ``paper-era`` grid (pymarl's
``qmix_beta``/``iql_beta`` settings) against the thresholds of today's plain learners (the ``quick`` grid).

::

    python benchmarks/paper_era_report.py --results results/paper-era --today results/quick --out docs/paper_era.md

For every method of the paper-era grid (its main grid, the preset ``ours`` and the 2-layer-hypernetwork QMIX) and
task: the seed-mean greedy evaluation return at the paper's Table 1 columns (5k / 50k / 300k) and at its best
point, and the first step at which the seed mean reaches today's plain threshold (90 % of the way from the random
policy to today's plain learner's final return at 50k, as ``marl report`` defines it), with the speed-up over the
paper-era plain learner and over today's. Also the prompted-step ratio over training (``prompt/ratio``).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from marl.bench.aggregate import threshold_return
from marl.run_folder import read_evaluations

TABLE_STEPS = (5_000, 50_000, 300_000)
DASH, TIMES = "\u2013", "\u00d7"  # as marl report writes them
THRESHOLD_SHARE = 0.9
TODAY_BUDGET = 50_000  # the quick grid's runs  # as marl report: 90 % of the way from random to plain's final return
RATIO_COLUMN = "prompt/ratio"


def run_folder(results: Path, run_id: str) -> Path:
    """:return: The one ``marl`` run folder of a harness run (``raw/<run id>/<group>/<task>_<k>``)."""
    folders = sorted(p.parent for p in (results / "raw" / run_id).glob("*/*/config.yml"))
    if len(folders) != 1:
        raise FileNotFoundError(f"{results / 'raw' / run_id} holds {len(folders)} run folders, expected 1")
    return folders[0]


def seed_curve(results: Path, run_ids: list[str], budget: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """
    :param budget: If given, every run must have evaluated at it.
    :return: Evaluation steps and the seed-mean return at each.
    :raises FileNotFoundError: A run is missing or (with ``budget``) not complete.
    """
    curves = [read_evaluations(run_folder(results, run_id)) for run_id in run_ids]
    if any(c is None or (budget is not None and c.timesteps[-1] < budget) for c in curves):
        raise FileNotFoundError(f"runs {run_ids} are not all complete")
    steps = curves[0].timesteps
    if any(not np.array_equal(c.timesteps, steps) for c in curves):
        raise ValueError(f"runs {run_ids} were evaluated at different steps")
    return steps, np.mean([c.results.mean(axis=1) for c in curves], axis=0)


def seed_finals(results: Path, run_ids: list[str], budget: int) -> np.ndarray:
    """:return: Each run's mean evaluation return at its last evaluation (the runs must be complete)."""
    seed_curve(results, run_ids, budget)  # raises for incomplete runs
    return np.array([read_evaluations(run_folder(results, run_id)).results[-1].mean() for run_id in run_ids])


def prompted_ratio(results: Path, run_ids: list[str]) -> float | None:
    """:return: The mean over seeds of the mean logged prompted-step ratio over training (None if unlogged)."""
    ratios = []
    for run_id in run_ids:
        with open(run_folder(results, run_id) / "progress.csv", newline="") as handle:
            values = [float(row[RATIO_COLUMN]) for row in csv.DictReader(handle) if row.get(RATIO_COLUMN)]
        if values:
            ratios.append(float(np.mean(values)))
    return float(np.mean(ratios)) if ratios else None


def first_reaching(steps: np.ndarray, curve: np.ndarray, threshold: float) -> int | None:
    """:return: The first step at which the curve reaches the threshold, or None."""
    reached = np.flatnonzero(curve >= threshold)
    return int(steps[reached[0]]) if len(reached) else None


def today_thresholds(today: Path) -> dict[tuple[str, str], tuple[float | None, int | None, int]]:
    """
    :return: ``(task, algo)`` to today's plain threshold (``marl report``'s rule, :func:`threshold_return`:
        ``None`` when the plain learner does not beat random by more than its seeds' spread), the step today's
        plain learner reaches it and that grid's budget.
    """
    plan = json.loads((today / "plan.json").read_text())
    budget = plan["profile"]["budget"]
    random = json.loads((today / "random_policy.json").read_text())
    out = {}
    for key, run_ids in plan["methods"].items():
        task, algo, prompt = key.split("/")
        if prompt != "none" or task not in random:
            continue
        finals = seed_finals(today, run_ids, budget)
        steps, curve = seed_curve(today, run_ids, budget)
        threshold = threshold_return(float(random[task]["mean"]), float(finals.mean()), float(finals.std()))
        out[task, algo] = (threshold, None if threshold is None else first_reaching(steps, curve, threshold), budget)
    return out


def paper_era_methods(plan: dict[str, Any]) -> dict[tuple[str, str, str], list[str]]:
    """:return: ``(task, algo, method label)`` to its run ids: the main grid, then every ablation variant."""
    methods: dict[tuple[str, str, str], list[str]] = {}
    for key, run_ids in plan["methods"].items():
        task, algo, prompt = key.split("/")
        methods[task, algo, "plain" if prompt == "none" else f"{prompt} (paper)"] = run_ids
    for name, variants in plan["ablations"].items():
        for value, run_ids in variants:
            spec = next(run for run in plan["runs"] if run["run_id"] == run_ids[0])
            if name.startswith("ours") and value == "ours":
                label = "tree (ours)"
            elif name.startswith("hypernet") and value == 2:
                label = ("plain" if spec["prompt"] == "none" else "tree (paper)") + ", 2-layer hypernet"
            else:
                continue  # the main grid's own runs
            methods[spec["task"], spec["algo"], label] = run_ids
    return methods


def _steps(value: int | None) -> str:
    return "not reached" if value is None else f"{value / 1000:g}k"


def _ratio(numerator: int | None, denominator: int | None, budget: int) -> str:
    """:return: ``numerator / denominator`` steps; ``> budget / denominator`` if the numerator never reached it."""
    if denominator is None:
        return DASH
    if numerator is None:
        return f"> {budget / denominator:.2f}{TIMES} (never within {budget / 1000:g}k)"
    return f"{numerator / denominator:.2f}{TIMES}"


def section(results: Path, today: Path) -> str:
    """:return: The markdown of the section (a method whose runs are not all there says so)."""
    plan = json.loads((results / "plan.json").read_text())
    profile = plan["profile"]
    budget = profile["budget"]
    thresholds = today_thresholds(today)
    curves: dict[tuple[str, str, str], tuple[np.ndarray, np.ndarray] | None] = {}
    for key, run_ids in paper_era_methods(plan).items():
        try:
            curves[key] = seed_curve(results, run_ids, budget)
        except FileNotFoundError:
            curves[key] = None
    header = (
        "| task | algo | method | 5k | 50k | 300k | best (step) | steps to today's threshold | speed-up vs paper-era "
        "plain | vs today's plain | prompted-step ratio |\n|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for (task, algo, label), curve_of in curves.items():
        if curve_of is None:
            rows.append(f"| {task} | {algo.upper()} | {label} | runs not complete |||||||| ")
            continue
        if (task, algo) not in thresholds:
            raise ValueError(f"{today} has no plain {algo} runs on {task}, whose threshold this section uses")
        threshold, today_steps, today_budget = thresholds[task, algo]
        steps, curve = curve_of
        best = int(np.argmax(curve))
        at = {int(s): float(v) for s, v in zip(steps, curve)}
        cells = [f"{at[s]:.1f}" if s in at else DASH for s in TABLE_STEPS]
        cells.append(f"{curve[best]:.1f} ({steps[best] / 1000:g}k)")
        if threshold is None:
            cells += ["no threshold (today's plain learner is not clearly above random)", DASH, DASH]
        else:
            reached = first_reaching(steps, curve, threshold)
            cells.append(f"{_steps(reached)} (threshold {threshold:.1f})")
            # A variant's prompted rows compare with the same variant's plain row (its runs must be complete).
            variant = label.partition(", ")[2]
            plain = curves.get((task, algo, "plain" + (f", {variant}" if variant else "")))
            if label.startswith("plain") or plain is None:
                cells.append(DASH)
            else:
                cells.append(_ratio(first_reaching(*plain, threshold), reached, budget))
            cells.append(_ratio(today_steps, reached, today_budget))
        ratio = prompted_ratio(results, run_ids=paper_era_methods(plan)[task, algo, label])
        cells.append(DASH if ratio is None else f"{ratio:.2f}")
        rows.append(f"| {task} | {algo.upper()} | {label} | " + " | ".join(cells) + " |")
    seeds = sorted({run["seed"] for run in plan["runs"]})
    return (
        f"Seed-mean greedy evaluation return (seeds {', '.join(map(str, seeds))}; {profile['eval_episodes']} episodes "
        f"every {profile['eval_freq'] / 1000:g}k steps) of the `{profile['name']}` grid; the threshold is today's "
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
