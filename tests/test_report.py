"""Tests of the report's arithmetic and formatting (``marl report``)."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from marl.bench.aggregate import (
    HEURISTIC_FILE,
    RANDOM_FILE,
    WIN_RATE,
    SeedCurve,
    first_step_reaching,
    heuristic_baselines,
    mean_std,
    random_baselines,
    share_of_range,
    speedup,
    threshold_return,
    values_at,
)
from marl.bench.report import MARKDOWN_FILE, REPORT_FILE, Report
from marl.bench.report_tables import bold_best, format_steps
from marl.plotting import RunCurve
from marl.run_folder import RunConfig

# ---- report arithmetic -----------------------------------------------------------------------------------


def test_threshold_is_ninety_percent_of_the_way_from_random_to_plain():
    assert threshold_return(-100.0, -50.0) == pytest.approx(-55.0)  # -100 + 0.9 * 50
    assert threshold_return(-79.0, -120.0) is None  # the plain learner is worse than random
    assert threshold_return(0.9, 1.0, plain_spread=0.7) is None  # better than random only by noise
    assert threshold_return(0.9, 2.0, plain_spread=0.7) == pytest.approx(1.89)


def test_steps_to_threshold_and_speedup():
    curve = SeedCurve(np.array([1000.0, 2000, 3000, 4000]), np.array([-90.0, -60, -54, -50]), np.zeros(4), 3)
    assert first_step_reaching(curve, -55.0) == 3000
    assert first_step_reaching(curve, -49.0) is None
    assert speedup(3000, 1000) == 3.0
    assert speedup(3000, None) is None


def test_values_at_takes_each_runs_latest_point_by_then():
    config = RunConfig("qmix", "spread-3", "none", 0, 10, 1, 1, 1, "cpu")
    a = RunCurve(Path("a"), config, np.array([500.0, 1000.0]), np.array([-3.0, -1.0]))
    b = RunCurve(Path("b"), config, np.array([1000.0]), np.array([-2.0]))
    assert values_at([a, b], 1000).tolist() == [-1.0, -2.0]
    assert values_at([a, b], 700).tolist() == [-3.0]
    assert mean_std(values_at([a, b], 1000)) == (-1.5, 0.5)
    # A run still going (--partial) has no value at steps more than an evaluation interval past its last point.
    assert values_at([a, b], 1400).tolist() == [-1.0, -2.0]
    assert values_at([a, b], 1500).tolist() == [-2.0]
    assert values_at([a, b], 2000).tolist() == []


def test_formatting():
    assert [format_steps(s) for s in (600, 1200, 7500, 50_000, 800_000, None)] == [
        "600",
        "1.2k",
        "7.5k",
        "50k",
        "800k",
        "not reached",
    ]
    assert bold_best([(-2.0, 0.5), (-1.0, 0.25), None]) == ["-2.00 ± 0.50", "**-1.00 ± 0.25**", "–"]  # noqa: RUF001


def test_random_policy_is_cached(tmp_path):
    first = random_baselines(tmp_path, ["spread-3"], 100)
    assert -200 < first["spread-3"]["mean"] < -40 and first["spread-3"]["episodes"] == 100
    cached = json.loads((tmp_path / RANDOM_FILE).read_text())
    cached["spread-3"]["mean"] = 123.0  # a cached value is used as is
    (tmp_path / RANDOM_FILE).write_text(json.dumps(cached))
    assert random_baselines(tmp_path, ["spread-3"], 100)["spread-3"]["mean"] == 123.0


def test_the_heuristic_is_measured_on_the_random_episodes_and_cached_for_tasks_that_have_one(tmp_path):
    random = random_baselines(tmp_path, ["spread-3"], 20)["spread-3"]
    heuristic = heuristic_baselines(tmp_path, ["spread-3", "rware-tiny-2ag", "smax-3m"], 20)
    assert list(heuristic) == ["spread-3"]  # RWARE and SMAX have no heuristic: no reference line, no share
    assert heuristic["spread-3"]["seed"] == random["seed"] and heuristic["spread-3"]["episodes"] == 20
    assert heuristic["spread-3"]["mean"] > random["mean"] + 20
    cached = json.loads((tmp_path / HEURISTIC_FILE).read_text())
    assert list(cached) == ["spread-3"]
    cached["spread-3"]["mean"] = 7.0
    (tmp_path / HEURISTIC_FILE).write_text(json.dumps(cached))
    assert heuristic_baselines(tmp_path, ["spread-3"], 20)["spread-3"]["mean"] == 7.0
    assert heuristic_baselines(tmp_path / "none", ["rware-tiny-2ag"], 20) == {}
    assert not (tmp_path / "none").exists()


def test_share_of_the_way_from_random_to_the_heuristic():
    assert share_of_range(-50.0, -80.0, -20.0) == pytest.approx(0.5)
    assert share_of_range(-90.0, -80.0, -20.0) == pytest.approx(-1 / 6)  # below random
    assert share_of_range(-50.0, -20.0, -80.0) is None  # a heuristic no better than random gives no scale


# ---- a committed results set ---------------------------------------------------------------------------------

COMMITTED = Path(__file__).resolve().parent.parent / "results" / "scaling-50"


def test_a_committed_report_regenerates_identically_but_for_its_generated_by_line(tmp_path):
    results = tmp_path / COMMITTED.name
    shutil.copytree(COMMITTED, results, ignore=shutil.ignore_patterns("*.png", MARKDOWN_FILE, REPORT_FILE))
    Report(results).write()  # the default place: the results folder's report.md, figures beside it
    written, committed = (results / MARKDOWN_FILE).read_text(), (COMMITTED / MARKDOWN_FILE).read_text()
    assert written.splitlines()[2].startswith("Generated by `marl report scaling-50` from runs of")
    assert (
        written.splitlines()[3:] == committed.splitlines()[3:]
        and written.splitlines()[:2] == committed.splitlines()[:2]
    )
    assert json.loads((results / REPORT_FILE).read_text()) == json.loads((COMMITTED / REPORT_FILE).read_text())
    assert "| spread-50 | QMIX | -9927.09 | -6482.44 |" in written  # the heuristic's row, shares of its range
    assert sorted(p.name for p in results.glob("*.png")) == sorted(p.name for p in COMMITTED.glob("*.png"))


def _log_win_rates(progress: Path) -> None:
    """Add a win rate to every evaluation row of a ``progress.csv`` (as a SMAX run logs it): its return > -10000."""
    with progress.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row[WIN_RATE] = "" if not row["eval/mean_reward"] else str(float(float(row["eval/mean_reward"]) > -10000))
    with progress.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_a_task_that_logs_a_win_rate_gets_its_figure_table_and_curve(tmp_path):
    results = tmp_path / COMMITTED.name
    shutil.copytree(COMMITTED, results, ignore=shutil.ignore_patterns("*.png", MARKDOWN_FILE, REPORT_FILE))
    for progress in results.glob("raw/**/progress.csv"):
        _log_win_rates(progress)
    data = Report(results).write()
    written = (results / MARKDOWN_FILE).read_text()
    assert "## Win rate" in written and "![greedy evaluation win rate" in written
    assert (results / "scaling-50_win_rate.png").is_file()
    plain, tree = data["methods"]["spread-50/qmix/none"], data["methods"]["spread-50/qmix/tree"]
    # Plain QMIX ends at -12208 ± 1051 (every seed below -10000: lost), prompted at -9543 ± 119 (every seed won).
    assert plain["win_rate_at"]["500000"] == (0.0, 0.0) and tree["win_rate_at"]["500000"] == (1.0, 0.0)
    assert tree["win_rate_curve"]["x"][-1] == 500000 and tree["win_rate_curve"]["n_runs"] == 3
    win_table = written.split("## Win rate")[1].split("## ")[0]
    assert "| spread-50 | 500k | **1.00 ± 0.00** | 0.00 ± 0.00 |" in win_table


def test_a_grid_without_plain_runs_still_gets_its_report(tmp_path):
    # prompting-pays-share trains only prompted runs (its plain baseline is another results set's).
    committed = COMMITTED.parent / "prompting-pays-share"
    results = tmp_path / committed.name
    shutil.copytree(committed, results, ignore=shutil.ignore_patterns("*.png", MARKDOWN_FILE, REPORT_FILE))
    data = Report(results).write()
    assert "spread-3-fixed/qmix/none" not in data["methods"]
    written = (results / MARKDOWN_FILE).read_text()
    assert "| prompt_share = 0.5 | 3 |" in written and "(spread-3-fixed)" in written


def test_the_reference_table_gives_each_methods_largest_fall_below_a_seeds_best(tmp_path):
    committed = COMMITTED.parent / "scaling-confirm-entity"
    results = tmp_path / committed.name
    shutil.copytree(committed, results, ignore=shutil.ignore_patterns("*.png", MARKDOWN_FILE, REPORT_FILE))
    Report(results).write()
    (row,) = [r for r in json.loads((results / REPORT_FILE).read_text())["heuristic_share"] if r["algo"] == "qmix"]
    falls = []
    for seed in (9, 10, 11):  # straight from the evaluations: the best evaluation against the last
        returns = np.load(results / "raw" / "qmix" / "spread-10" / f"seed{seed}" / "evaluations.npz")["results"]
        falls.append(returns.mean(axis=1).max() - returns.mean(axis=1)[-1])
    assert row["largest_fall"]["none"] == pytest.approx(max(falls) / (row["heuristic"] - row["random"]))
    assert 0.25 < row["largest_fall"]["none"] < 0.35  # seed 10 falls from -414 to -503
    assert "-414.22 ± 63.89 (40%; fall 29%)" in (results / MARKDOWN_FILE).read_text()


def test_a_method_without_runs_yet_is_reported_as_such_not_as_never_reaching_the_threshold(tmp_path):
    committed = COMMITTED.parent / "scaling-1m"  # plain QMIX clears random on spread-3: a threshold to reach
    results = tmp_path / committed.name
    shutil.copytree(committed, results, ignore=shutil.ignore_patterns("*.png", MARKDOWN_FILE, REPORT_FILE))
    shutil.rmtree(results / "raw" / "qmix_tree")  # the prompted runs have not started
    Report(results).write()
    came_out = (results / MARKDOWN_FILE).read_text().split("## What came out")[1].split("## ")[0]
    assert "- **spread-3, QMIX**: threshold" in came_out and "QMIX+tree: no complete runs yet" in came_out
    assert "did not reach" not in came_out and "did **not** reach the threshold sooner" not in came_out
    rows = json.loads((results / REPORT_FILE).read_text())["steps_to_threshold"]
    spread3 = next(row for row in rows if row["task"] == "spread-3")
    assert list(spread3["steps"]) == ["none"] and spread3["speedup"] == {}
