"""``marl bench --reuse``: complete runs of other results folders with this plan's settings are copied in."""

from __future__ import annotations

import fcntl
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from marl.bench.aggregate import load_runs
from marl.bench.plan import expand, load_plan, resolved_hyperparameters, write_plan
from marl.bench.profile import load_profile
from marl.bench.records import SUMMARY_FILE, append_run_rows, read_run_rows
from marl.bench.reuse import copy_run, find_source, load_sources
from marl.bench.run_state import inspect_run
from marl.cli import main
from marl.run_folder import RunConfig, write_run_config


def _profile_file(folder: Path, name: str, **changes) -> Path:
    data = {
        "name": name,
        "budget": 1000,
        "seeds": [0, 1],
        "algos": ["qmix"],
        "prompts": ["none"],
        "tasks": ["spread-3"],
        "eval_freq": 500,
        "eval_episodes": 20,
        "save_freq": 500,
        **changes,
    }
    path = folder / f"{name}.yml"
    path.write_text(yaml.safe_dump(data))
    return path


def _complete_set(results: Path, profile: Path, cpu_s: float = 30.0) -> None:
    """A results folder whose main runs are complete (as a committed set keeps them), with their runs.csv rows."""
    plan = expand(load_profile(str(profile)))
    write_plan(plan, results)
    for spec in plan.runs:
        root = results / spec.root
        root.mkdir(parents=True)
        hyperparameters = resolved_hyperparameters(spec.algo, spec.prompt, spec.task, spec.params, spec.conf)
        write_run_config(root, RunConfig(**spec.run_settings, device="cpu", hyperparameters=hyperparameters))
        returns = np.full((2, 20), -60.0 - spec.seed)
        np.savez(root / "evaluations.npz", timesteps=np.array([500, 1000]), results=returns, ep_lengths=returns * 0)
        (root / "progress.csv").write_text("time/total_timesteps\n1000\n")
        row = {"run_id": spec.run_id, "algo": spec.algo, "prompt": spec.prompt, "task": spec.task}
        row |= {"seed": spec.seed, "action": "new", "start_step": 0, "end_step": 1000, "returncode": 0}
        append_run_rows(results, [row | {"wall_s": 2 * cpu_s, "cpu_s": cpu_s}])


def test_a_later_stage_copies_in_the_runs_an_earlier_one_trained_with_its_settings(tmp_path, capsys):
    first, results = tmp_path / "first", tmp_path / "second"
    _complete_set(first, _profile_file(tmp_path, "first", params={"learning_rate": 0.0005}))
    ablation = {"param": "learning_rate", "values": [0.001, 0.0005], "algo": "qmix", "prompt": "none"}
    ablation |= {"task": "spread-3", "seeds": [0, 1], "title": "learning rate"}
    second = _profile_file(tmp_path, "second", params={"learning_rate": 0.001}, ablations={"lr": ablation})
    args = ["bench", "--profile", str(second), "--results", str(results), "--reuse", str(first)]

    assert main([*args, "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "4 runs planned, 4 selected, 0 complete, 2 copied in, 2 to run" in out
    # The earlier main grid is this one's ablation row: another run id, the same settings.
    copied = "qmix/spread-3/learning_rate=0.0005/seed0"
    assert f"  copy     {copied} (from {first}:qmix/spread-3/seed0)" in out
    assert "  new      qmix/spread-3/seed0" in out  # learning rate 0.001 was never trained
    assert not results.exists()

    assert main([*args, "--only", "learning_rate=0.0005"]) == 0
    assert "0 complete, 2 copied in, 0 to run" in capsys.readouterr().out
    summary = json.loads((results / SUMMARY_FILE).read_text())
    assert (summary["runs_complete"], summary["invocations"]) == (2, [])  # copying in launched nothing
    plan = load_plan(results)
    assert inspect_run(plan.run(copied), results).action == "complete"
    rows = read_run_rows(results)
    assert [(row["run_id"], row["copied_from"]) for row in rows] == [
        (copied, f"{first}:qmix/spread-3/seed0"),
        ("qmix/spread-3/learning_rate=0.0005/seed1", f"{first}:qmix/spread-3/seed1"),
    ]
    runs = load_runs(results, plan)
    assert runs[copied].cpu_s == 30.0 and runs[copied].steps_trained == 1000  # the report's costs cover it
    assert runs[copied].eval_curve.returns.tolist() == [-60.0, -60.0]

    assert main([*args, "--only", "learning_rate=0.0005"]) == 0  # complete now: nothing is copied twice
    assert "2 complete, 0 copied in, 0 to run" in capsys.readouterr().out
    assert len(read_run_rows(results)) == 2
    # A copy of a copy names the run first trained.
    third = tmp_path / "third"
    assert main([*args[:3], "--results", str(third), "--reuse", str(results), "--only", "learning_rate=0.0005"]) == 0
    assert {row["copied_from"] for row in read_run_rows(third) if "0.0005" in row["run_id"]} == {
        f"{first}:qmix/spread-3/seed0",
        f"{first}:qmix/spread-3/seed1",
    }


@pytest.mark.parametrize(
    "change, copied",
    [
        ({"budget": 2000}, 0),
        ({"eval_episodes": 10}, 0),
        ({"params": {"learning_rate": 0.001}}, 0),
        ({"conf": "paper-era"}, 0),  # the same --params over another zoo config: other hyperparameters
        ({"params": {"prompt_config.preset": "ours"}}, 2),  # what a plain run ignores
    ],
)
def test_only_runs_with_this_plans_settings_are_copied(tmp_path, capsys, change, copied):
    first = tmp_path / "first"
    _complete_set(first, _profile_file(tmp_path, "first"))
    second = _profile_file(tmp_path, "second", **change)
    args = ["bench", "--profile", str(second), "--results", str(tmp_path / "r"), "--reuse", str(first)]
    assert main([*args, "--dry-run"]) == 0
    assert f"{copied} copied in" in capsys.readouterr().out


def test_a_stale_run_is_replaced_a_locked_one_kept_and_a_run_without_rows_named(tmp_path):
    first, results = tmp_path / "first", tmp_path / "second"
    profile = _profile_file(tmp_path, "first")
    _complete_set(first, profile)
    (first / "runs.csv").unlink()  # copied into the source by hand: no cost known
    plan = expand(load_profile(str(profile)))
    stale, locked = plan.runs
    stale_root = results / stale.root
    stale_root.mkdir(parents=True)
    write_run_config(stale_root, RunConfig(**stale.run_settings, device="cpu"))  # started, no checkpoint
    (stale_root / "train.log").write_text("the first attempt\n")
    (results / locked.root).mkdir(parents=True)
    with (results / locked.root / "train.log").open("ab") as log:
        fcntl.flock(log, fcntl.LOCK_EX)  # a marl train of this run is alive
        assert copy_run(stale, find_source(stale, load_sources([first])), results)
        assert not copy_run(locked, find_source(locked, load_sources([first])), results)
    assert inspect_run(stale, results).action == "complete" and inspect_run(locked, results).action == "new"
    assert "the first attempt" in (stale_root / "train.log").read_text()
    (row,) = read_run_rows(results)
    assert (row["run_id"], row["action"], row["end_step"]) == (stale.run_id, "copied", "0")
    assert row["copied_from"] == f"{first}:{stale.run_id}"


def test_bad_reuse_folders_get_one_line_errors(tmp_path, capsys):
    profile = _profile_file(tmp_path, "p")
    results = tmp_path / "r"
    _complete_set(results, profile)
    assert main(["bench", "--profile", str(profile), "--results", str(results), "--reuse", str(results)]) == 1
    assert "is the --results folder itself" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["bench", "--profile", str(profile), "--results", str(tmp_path / "s"), "--reuse", str(empty)]) == 1
    assert "has no plan.json" in capsys.readouterr().err
