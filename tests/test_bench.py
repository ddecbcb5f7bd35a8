"""
``marl bench`` end to end on the ``smoke`` profile: a grid runs, skips complete runs, resumes interrupted ones and
reports, on the local process pool and on Ray.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from marl.bench.aggregate import COLLABORATIVE_FILE
from marl.bench.plan import RunState, find_run_folder, inspect_run, load_plan
from marl.bench.records import RUNS_FILE, SUMMARY_FILE
from marl.bench.report import REPORT_FILE
from marl.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import collaborative

# ---- end to end --------------------------------------------------------------------------------------------


def test_smoke_grid_runs_skips_resumes_and_reports(tmp_path, capsys):
    results, out = tmp_path / "results", tmp_path / "docs" / "results.md"
    args = ["--profile", "smoke", "--results", str(results), "--jobs", "2", "--only", "qmix"]
    assert main(["bench", *args]) == 0
    with (results / RUNS_FILE).open() as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 3 and {row["returncode"] for row in rows} == {"0"}
    assert {row["end_step"] for row in rows} == {"1200"}
    assert all(float(row["cpu_s"]) > 0 for row in rows)
    summary = json.loads((results / SUMMARY_FILE).read_text())
    assert summary["runs_complete"] == 3 and summary["total_wall_s"] > 0

    capsys.readouterr()
    assert main(["bench", *args]) == 0  # everything is complete: nothing runs
    assert "3 complete, 0 to run" in capsys.readouterr().out
    # A run whose evaluations reach the budget stays complete without its model (committed result sets keep
    # only config.yml, progress.csv and evaluations.npz); one whose evaluations stop short is resumed.
    plan = load_plan(results)
    spec = plan.run("qmix/spread-3/seed0")
    folder = find_run_folder(results / spec.root, spec.task)
    (folder / "model.zip").unlink()
    assert inspect_run(spec, results) == RunState("complete", folder, 1200)
    evaluations = dict(np.load(folder / "evaluations.npz"))
    np.savez(folder / "evaluations.npz", **{key: value[:-1] for key, value in evaluations.items()})
    assert inspect_run(spec, results) == RunState("resume", folder, 1200)

    assert main(["report", str(results), "--out", str(out)]) == 0
    assert json.loads((results / REPORT_FILE).read_text())["runs_used"] == 2  # complete runs only
    assert main(["report", str(results), "--out", str(out), "--partial"]) == 0
    text = out.read_text()
    assert "**Table 1: QMIX**" in text and "## Steps to threshold" in text and "switch_threshold = 0.3" in text
    for name in ("eval", "train_return", "prompt_ratio", "ablations"):
        assert (out.parent / f"smoke_{name}.png").stat().st_size > 1000
    data = json.loads((results / REPORT_FILE).read_text())
    assert data["runs_used"] == 3 and data["methods"]["spread-3/iql/none"]["seeds"] == []
    (wall,) = [row for row in data["wall_clock"] if (row["algo"], row["prompt"]) == ("qmix", "tree")]
    assert wall["cpu_s_per_1k"][0] > 0 and wall["wall_overhead"] > 0 and wall["cpu_overhead"] > 0
    tree = data["methods"]["spread-3/qmix/tree"]
    assert tree["seeds"] == [0] and tree["prompt_ratio_curve"]["x"][-1] <= 1200

    # The collaborative controller at every checkpoint, beside the utility policy (which matches the log).
    assert collaborative.main(["--results", str(results)]) == 0
    rows = json.loads((results / COLLABORATIVE_FILE).read_text())
    assert list(rows) == ["qmix_tree/spread-3/seed0"]
    tree_rows = rows["qmix_tree/spread-3/seed0"]
    assert tree_rows["steps"] == [600, 1200] and tree_rows["episodes"] == 20
    np.testing.assert_allclose(tree_rows["utility"], tree_rows["logged_utility"])
    assert all(0 < ratio <= 1 for ratio in tree_rows["prompted_ratio"])
    capsys.readouterr()
    assert collaborative.main(["--results", str(results)]) == 0  # nothing new to evaluate
    assert "qmix_tree" not in capsys.readouterr().out
    assert main(["report", str(results), "--out", str(out), "--partial"]) == 0
    assert "## Collaborative controller" in out.read_text()
    assert (out.parent / "smoke_collaborative.png").stat().st_size > 1000


def test_smoke_single_agent_comparison_runs_into_the_same_report(tmp_path):
    results, out = tmp_path / "results", tmp_path / "docs" / "results.md"
    assert main(["bench", "--profile", "smoke", "--results", str(results), "--jobs", "2", "--only", "drqn"]) == 0
    plan = load_plan(results)
    for run_id in ("drqn/spread-1/seed0", "drqn_tree/spread-1/seed0"):
        spec = plan.run(run_id)
        assert inspect_run(spec, results).action == "complete"
    assert main(["report", str(results), "--out", str(out), "--partial"]) == 0
    text = out.read_text()
    assert "**Table 3: DRQN**" in text and "| spread-1 | 1.2k |" in text and "DRQN+tree" in text
    data = json.loads((results / REPORT_FILE).read_text())
    assert data["methods"]["spread-1/drqn/tree"]["seeds"] == [0]
    assert "spread-1" in data["random_policy"]
    (row,) = [row for row in data["steps_to_threshold"] if row["algo"] == "drqn"]
    assert row["task"] == "spread-1" and set(row["steps"]) == {"none", "tree"}
    # The single-agent runs have no collaborative-controller evaluation: nothing to evaluate, no error.
    assert collaborative.main(["--results", str(results)]) == 0
    assert not (results / COLLABORATIVE_FILE).exists()
