"""
``marl bench`` end to end on the ``smoke`` profile: a grid runs, skips complete runs, resumes interrupted ones and
reports, on the local process pool and on Ray.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from marl.bench.aggregate import COLLABORATIVE_FILE
from marl.bench.plan import RunSpec, load_plan
from marl.bench.records import (
    RUNS_COLUMNS,
    RUNS_FILE,
    SUMMARY_FILE,
    Attempt,
    GridSummary,
    append_run_row,
    read_run_rows,
)
from marl.bench.report import REPORT_FILE
from marl.bench.run_state import RunState, find_run_folder, inspect_run
from marl.bench.runner import INTERRUPTED, LOG_FILE, wait_with_usage
from marl.checkpointing import latest_checkpoint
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
    assert all(float(row["cpu_s"]) > 0 and float(row["peak_rss_mb"]) > 100 for row in rows)
    summary = json.loads((results / SUMMARY_FILE).read_text())
    assert summary["runs_complete"] == 3 and summary["total_wall_s"] > 0
    # A complete run keeps its checkpointed models, not its resume points (without --keep-replays).
    folders = sorted((results / "raw").rglob("checkpoints"))
    assert len(folders) == 3
    for checkpoints in folders:
        assert sorted(path.name for path in checkpoints.iterdir()) == [
            "rl_model_1200_steps.zip",
            "rl_model_600_steps.zip",
        ]
    assert "complete; deleted its resume point" in capsys.readouterr().out

    assert main(["bench", *args]) == 0  # everything is complete: nothing runs
    assert "3 complete, 0 to run" in capsys.readouterr().out
    # A run whose evaluations reach the budget stays complete without its model (committed result sets keep
    # only config.yml, progress.csv and evaluations.npz); one whose evaluations stop short has no resume point
    # left (the complete run's was deleted), so it starts over.
    plan = load_plan(results)
    spec = plan.run("qmix/spread-3/seed0")
    folder = find_run_folder(results / spec.root, spec.task)
    assert folder == results / spec.root and (folder / LOG_FILE).is_file()  # the run folder is the run's own
    (folder / "model.zip").unlink()
    assert inspect_run(spec, results) == RunState("complete", folder, 1200)
    evaluations = dict(np.load(folder / "evaluations.npz"))
    np.savez(folder / "evaluations.npz", **{key: value[:-1] for key, value in evaluations.items()})
    assert inspect_run(spec, results) == RunState("new", stale=folder)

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
    assert wall["peak_rss_mb"][0] > 100 and "peak memory (MB)" in text
    (ablation,) = data["ablations"].values()
    assert all(row["cpu_s_per_1k"][0] > 0 for row in ablation) and "| tree nodes | CPU s / 1k steps |" in text
    (diagnostics,) = [row for row in data["prompting"] if (row["algo"], row["prompt"]) == ("qmix", "tree")]
    assert list(diagnostics["ratio_at"]) == ["600", "1200"] and 0 < diagnostics["ratio_at"]["600"][0] <= 1
    assert diagnostics["ratio_at"]["1200"][0] == pytest.approx(diagnostics["ratio_final"][0])
    tree = data["methods"]["spread-3/qmix/tree"]
    assert tree["seeds"] == [0] and tree["prompt_ratio_curve"]["x"][-1] <= 1200
    # An attempt that kept no steps (killed before its first checkpoint, then run again) is not in the cost.
    with (results / RUNS_FILE).open("a", newline="") as handle:
        failed = {"run_id": "qmix_tree/spread-3/seed0", "start_step": 0, "end_step": 0, "returncode": -9}
        csv.writer(handle).writerow([failed.get(column, 9999.0) for column in RUNS_COLUMNS])
    assert main(["report", str(results), "--out", str(out), "--partial"]) == 0
    rows = json.loads((results / REPORT_FILE).read_text())["wall_clock"]
    assert [row for row in rows if (row["algo"], row["prompt"]) == ("qmix", "tree")] == [wall]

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


def test_keep_replays_keeps_a_complete_runs_last_resume_point(tmp_path):
    results = tmp_path / "results"
    assert main(["bench", "--profile", "smoke", "--results", str(results), "--only", "iql/", "--keep-replays"]) == 0
    spec = load_plan(results).run("iql/spread-3/seed0")
    checkpoint = latest_checkpoint(find_run_folder(results / spec.root, spec.task))
    assert checkpoint.timesteps == 1200 and checkpoint.training_state is not None


def test_each_process_gets_its_own_peak_memory_and_cpu_time():
    # One after the other from one parent (this test process, a few hundred MB), as a worker runs its runs: each
    # gets its own peak, not the parent's or the previous child's (ru_maxrss and RUSAGE_CHILDREN would mix them).
    big = subprocess.Popen([sys.executable, "-c", "import time; b = bytearray(400 * 2**20); time.sleep(1.5)"])
    big_usage = wait_with_usage(big)
    small = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1.5)"])
    small_usage = wait_with_usage(small)
    assert big.returncode == small.returncode == 0
    assert big_usage.peak_rss_mb > 400 > 50 > small_usage.peak_rss_mb > 1
    assert big_usage.cpu_s > small_usage.cpu_s > 0
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    assert wait_with_usage(sleeper, timeout=0.2) is None and sleeper.returncode is None
    sleeper.kill()
    assert wait_with_usage(sleeper) is not None and sleeper.returncode == -signal.SIGKILL


def test_smoke_single_agent_comparison_runs_into_the_same_report(tmp_path):
    results, out = tmp_path / "results", tmp_path / "docs" / "results.md"
    args = ["--profile", "smoke", "--results", str(results), "--jobs", "2", "--only", "drqn", "--flush-denormals"]
    assert main(["bench", *args]) == 0
    assert {row["flush_denormals"] for row in read_run_rows(results)} == {"1"}
    plan = load_plan(results)
    for run_id in ("drqn/spread-1/seed0", "drqn_tree/spread-1/seed0"):
        spec = plan.run(run_id)
        assert inspect_run(spec, results).action == "complete"
    assert main(["report", str(results), "--out", str(out), "--partial"]) == 0
    text = out.read_text()
    assert "**Table 3: DRQN**" in text and "| spread-1 | 1.2k |" in text and "DRQN+tree" in text
    assert "runs with flushed denormals" in text and " 1 of 1 |" in text
    data = json.loads((results / REPORT_FILE).read_text())
    assert data["methods"]["spread-1/drqn/tree"]["seeds"] == [0]
    assert "spread-1" in data["random_policy"]
    (row,) = [row for row in data["steps_to_threshold"] if row["algo"] == "drqn"]
    assert row["task"] == "spread-1" and set(row["steps"]) == {"none", "tree"}
    # The single-agent runs have no collaborative-controller evaluation: nothing to evaluate, no error.
    assert collaborative.main(["--results", str(results)]) == 0
    assert not (results / COLLABORATIVE_FILE).exists()


def test_a_runs_csv_from_before_a_column_existed_gets_it_on_the_next_append(tmp_path):
    spec = RunSpec("qmix/spread-3/seed0", "qmix", "none", "spread-3", 0, 1200, 600, 5, 600)
    old_columns = [column for column in RUNS_COLUMNS if column not in ("flush_denormals", "copied_from")]
    with (tmp_path / RUNS_FILE).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=old_columns)
        writer.writeheader()
        first = Attempt(spec, "new", 0, "t0").row(jobs=1)
        writer.writerow({key: value for key, value in first.items() if key in old_columns})
    append_run_row(tmp_path, Attempt(spec, "resume", 600, "t1", flush_denormals=True), jobs=1)
    header = (tmp_path / RUNS_FILE).read_text().splitlines()[0].split(",")
    assert header == list(RUNS_COLUMNS)
    rows = read_run_rows(tmp_path)
    assert [(row["action"], row["flush_denormals"]) for row in rows] == [("new", ""), ("resume", "1")]


def test_concurrent_invocations_keep_each_others_summary_records(tmp_path):
    # Two harness processes on one folder, each loaded summary.json before the other wrote its invocation.
    first, second = GridSummary("smoke", 1200, 3), GridSummary("smoke", 1200, 3)
    started = "2026-01-01T10:00:00+00:00"
    mine = {"started_at": started, "pid": 1, "wall_s": 5.0}
    first.invocations.append(mine)
    first.save(tmp_path)
    second.invocations.append({"started_at": started, "pid": 2, "wall_s": 1.0})
    second.save(tmp_path)
    mine["wall_s"] = 9.0
    first.save(tmp_path)
    summary = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert [(inv["pid"], inv["wall_s"]) for inv in summary["invocations"]] == [(1, 9.0), (2, 1.0)]
    assert summary["total_wall_s"] == 10.0


# ---- backends ----------------------------------------------------------------------------------------------

ONE_RUN = ["--profile", "smoke", "--only", "qmix/spread-3/seed0"]


def _evaluations_of(results: Path) -> dict[str, dict[str, np.ndarray]]:
    """:return: Each run's ``evaluations.npz``, by run id."""
    plan = load_plan(results)
    found = {}
    for spec in plan.runs:
        folder = find_run_folder(results / spec.root, spec.task)
        if folder is not None:
            found[spec.run_id] = dict(np.load(folder / "evaluations.npz"))
    return found


def _assert_same_evaluations(a: Path, b: Path) -> None:
    first, second = _evaluations_of(a), _evaluations_of(b)
    assert first and list(first) == list(second)
    for run_id, arrays in first.items():
        for key, value in arrays.items():
            np.testing.assert_array_equal(value, second[run_id][key], err_msg=f"{run_id}: {key}")


def _start_bench(results: Path, *args: str) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "marl", "bench", *ONE_RUN, "--results", str(results), *args]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_for_checkpoint(results: Path, process: subprocess.Popen[str], timeout: float = 120.0) -> Path:
    """:return: The one run's folder, once it holds a checkpoint."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        folders = list((results / "raw").glob("*/*/seed0/config.yml"))
        if folders and latest_checkpoint(folders[0].parent) is not None:
            return folders[0].parent
        time.sleep(0.2)
    raise AssertionError(f"no checkpoint appeared; bench output:\n{process.communicate()[0]}")


def test_ray_backend_gives_the_evaluations_of_the_local_pool(tmp_path):
    local, ray = tmp_path / "local", tmp_path / "ray"
    assert main(["bench", *ONE_RUN, "--results", str(local), "--budget", "600"]) == 0
    assert main(["bench", *ONE_RUN, "--results", str(ray), "--budget", "600", "--backend", "ray", "--jobs", "1"]) == 0
    _assert_same_evaluations(local, ray)
    (row,) = read_run_rows(ray)
    assert row["returncode"] == "0" and row["end_step"] == "600" and float(row["cpu_s"]) > 0
    assert json.loads((ray / SUMMARY_FILE).read_text())["invocations"][0]["backend"] == "ray"


@pytest.mark.parametrize("backend", ["local", pytest.param("ray", marks=pytest.mark.slow)])
def test_ctrl_c_stops_a_run_at_a_checkpoint_and_the_next_invocation_resumes_it(tmp_path, backend):
    results = tmp_path / "results"
    process = _start_bench(results, "--budget", "2400", "--backend", backend)
    _wait_for_checkpoint(results, process)
    process.send_signal(signal.SIGINT)
    output = process.communicate(timeout=180)[0]
    assert process.returncode == INTERRUPTED, output
    (row,) = read_run_rows(results)
    assert row["returncode"] == str(INTERRUPTED) and 600 <= int(row["end_step"]) < 2400, output
    assert main(["bench", *ONE_RUN, "--results", str(results), "--budget", "2400", "--backend", backend]) == 0
    resumed = read_run_rows(results)[-1]
    assert resumed["action"] == "resume" and resumed["start_step"] == row["end_step"] and resumed["end_step"] == "2400"


def _train_commands(folder: Path) -> list[str]:
    """:return: The ``marl train`` command lines in a run's ``train.log``, one per process."""
    return [line for line in (folder / LOG_FILE).read_text().splitlines() if " pid " in line]


def _ray_run_at_its_first_checkpoint(results: Path) -> tuple[subprocess.Popen[str], Path, int]:
    """:return: ``marl bench --backend ray`` of one run, its run folder and the pid of its ``marl train``."""
    process = _start_bench(results, "--budget", "2400", "--backend", "ray")
    folder = _wait_for_checkpoint(results, process)
    (command,) = _train_commands(folder)
    return process, folder, int(command.split(" pid ")[1].split(":")[0])


@pytest.mark.slow
def test_a_ray_task_whose_run_is_killed_is_retried_and_resumes(tmp_path):
    results = tmp_path / "results"
    process, folder, pid = _ray_run_at_its_first_checkpoint(results)
    os.kill(pid, signal.SIGKILL)
    output = process.communicate(timeout=300)[0]
    assert process.returncode == 0, output
    commands = _train_commands(folder)
    assert len(commands) == 2 and "--resume" in commands[1]
    (row,) = read_run_rows(results)  # the killed process's task was retried; the retry's row
    assert row["action"] == "resume" and int(row["start_step"]) >= 600 and row["end_step"] == "2400"


@pytest.mark.slow
def test_a_run_outlives_its_killed_ray_worker_and_the_retry_waits_for_it(tmp_path):
    results = tmp_path / "results"
    process, folder, pid = _ray_run_at_its_first_checkpoint(results)
    worker = int(Path(f"/proc/{pid}/stat").read_text().split()[3])
    os.kill(worker, signal.SIGKILL)  # the Ray worker that waits for marl train
    output = process.communicate(timeout=300)[0]
    assert process.returncode == 0, output
    spec = load_plan(results).run("qmix/spread-3/seed0")
    assert inspect_run(spec, results).action == "complete"
    # Either marl train ran on to the end and the retry found the run complete, or it died with its worker and
    # the retry resumed it; never two processes of one run at once.
    commands = _train_commands(folder)
    assert len(commands) == 1 or "--resume" in commands[1], commands


@pytest.mark.slow
def test_smoke_profile_gives_identical_evaluations_with_two_jobs_and_on_ray(tmp_path):
    local, ray = tmp_path / "local", tmp_path / "ray"
    assert main(["bench", "--profile", "smoke", "--results", str(local), "--jobs", "2"]) == 0
    assert main(["bench", "--profile", "smoke", "--results", str(ray), "--backend", "ray", "--jobs", "2"]) == 0
    assert len(_evaluations_of(local)) == 7
    _assert_same_evaluations(local, ray)
