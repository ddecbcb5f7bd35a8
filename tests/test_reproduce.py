"""Tests of the experiment harness (benchmarks/reproduce.py) and the report generator (benchmarks/report.py)."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from marl.cli import parse_params
from marl.plotting import RunCurve
from marl.run_folder import RunConfig, checkpoint_paths, write_run_config

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import collaborative
import report
import reproduce
import scaling


def _profile(**changes):
    data = {
        "name": "t",
        "budget": 1000,
        "seeds": [0, 1],
        "algos": ["qmix"],
        "prompts": ["none", "tree"],
        "tasks": ["spread-3"],
        "eval_freq": 500,
        "eval_episodes": 20,
        "save_freq": 500,
    }
    data.update(changes)
    return reproduce.Profile.from_dict(data)


# ---- profiles and expansion --------------------------------------------------------------------------------


def test_quick_profile_expands_to_its_grid_and_shares_default_ablation_runs():
    plan = reproduce.expand(reproduce.load_profile("quick"))
    # 3 tasks x 2 algos x 3 modes x 3 seeds = 54 main runs; ablations add 5 + 4 + 1 + 1 new variants x 2 seeds
    # = 22; the single-agent comparison DRQN x 3 modes x 3 seeds on spread-1 another 9.
    assert len(plan.runs) == 54 + 22 + 9
    assert len(plan.methods) == 18 + 3 and all(len(ids) == 3 for ids in plan.methods.values())
    assert plan.methods["spread-1/drqn/tree"] == [f"drqn_tree/spread-1/seed{seed}" for seed in (0, 1, 2)]
    assert plan.profile.all_tasks == ("spread-3", "tag-3", "reference-5", "spread-1")
    assert {run.budget for run in plan.runs} == {50_000}
    assert {run.eval_freq for run in plan.runs} == {2500} and {run.eval_episodes for run in plan.runs} == {20}
    # The zoo config's own values are the main grid's runs, not trained twice.
    default = dict(plan.ablations["switch_threshold"])[0.1]
    assert default == ["qmix_tree/spread-3/seed0", "qmix_tree/spread-3/seed1"]
    assert dict(plan.ablations["predictor_backbone"])["gru"] == default
    assert dict(plan.ablations["sample_width"])[15] == default
    assert dict(plan.ablations["switch_reduction"])["max"] == [
        "qmix_tree/reference-5/seed0",
        "qmix_tree/reference-5/seed1",
    ]
    schedule = plan.run(dict(plan.ablations["switch_threshold"])[None][0])
    # The profile pins the committed runs' mpe2 envs; the single-agent grid has no env_backend.
    mpe2 = ("env_backend", "mpe2")
    assert schedule.params == (mpe2, ("prompt_config.switch_threshold", None))
    assert "null" in schedule.param_items[1]
    transformer = plan.run(dict(plan.ablations["predictor_backbone"])["transformer"][1])
    assert transformer.run_id == "qmix_tree/spread-3/prompt_config.predictor_backbone=transformer/seed1"
    assert transformer.params == (mpe2, ("prompt_config.predictor_backbone", "transformer"))
    assert plan.run("drqn/spread-1/seed0").params == ()
    # Plain and prompted runs differ only by the prompt mode.
    for ids in zip(*(plan.methods[f"tag-3/iql/{p}"] for p in ("none", "tree", "pool"))):
        runs = [plan.run(i) for i in ids]
        assert {(r.seed, r.budget, r.params) for r in runs} == {(runs[0].seed, 50_000, (mpe2,))}
        assert [r.prompt for r in runs] == ["none", "tree", "pool"]


def test_paper_profile_has_five_seeds_and_the_full_budget():
    plan = reproduce.expand(reproduce.load_profile("paper"))
    assert len(plan.runs) == 3 * 2 * 3 * 5 + (5 + 4 + 1 + 1) * 5 + 3 * 5
    assert {run.budget for run in plan.runs} == {800_000}
    assert plan.profile.report_steps == (5000, 50_000, 300_000, 700_000, 800_000)


def test_paper_era_profile_trains_every_multi_agent_run_with_its_own_zoo_configs(tmp_path):
    plan = reproduce.expand(reproduce.load_profile("paper-era"))
    # 2 algos x 3 modes x 2 tasks x 3 seeds, the preset `ours` as a fourth method (tree) for each pair, and QMIX
    # (plain, tree) with the 2-layer hypernetwork on spread-3.
    assert len(plan.runs) == 36 + 12 + 6
    assert {run.conf for run in plan.runs} == {"paper-era"}
    ours = plan.run(dict(plan.ablations["ours_iql_reference5"])["ours"][0])
    args = ours.train_args(tmp_path)
    assert args[args.index("--conf") + 1] == str(Path("zoo_configs", "paper-era", "iql.yml"))
    assert ours.params == (("prompt_config.preset", "ours"), ("env_backend", "vector"))
    # The paper preset is the main grid's tree run, and the conf's values are what the runs resolve to.
    assert dict(plan.ablations["ours_qmix_spread3"])["paper"] == plan.methods["spread-3/qmix/tree"]
    resolved = reproduce.resolved_hyperparameters("qmix", "none", "spread-3", (), "paper-era")
    assert (resolved["optimizer"], resolved["n_envs"], resolved["standardise_rewards"]) == ("rmsprop", 8, False)
    # The conf travels through plan.json; a plan without one (every older one) reads as the top-level configs.
    reproduce.write_plan(plan, tmp_path)
    assert reproduce.load_plan(tmp_path) == plan
    assert "conf" not in reproduce.expand(_profile()).to_dict()["runs"][0]


def test_a_grown_profile_keeps_the_results_of_the_old_one(tmp_path, capsys):
    smaller = reproduce.expand(_profile())
    reproduce.write_plan(smaller, tmp_path)
    grown = reproduce.expand(_profile(single_agent={"algos": ["drqn"], "prompts": ["none"], "tasks": ["spread-1"]}))
    reproduce.write_plan(grown, tmp_path)
    assert "2 new runs; plan updated" in capsys.readouterr().out
    assert reproduce.load_plan(tmp_path).methods["spread-1/drqn/none"] == ["drqn/spread-1/seed0", "drqn/spread-1/seed1"]
    # A plan that changes or drops runs of the folder's plan is refused, naming them.
    with pytest.raises(ValueError, match=r"changes 4 of its runs \(qmix/spread-3/seed0, "):
        reproduce.write_plan(reproduce.expand(_profile(eval_freq=250)), tmp_path)
    with pytest.raises(ValueError, match=r"drops 4 of its runs \(qmix/spread-3/seed1, qmix_tree/spread-3/seed1, "):
        reproduce.write_plan(reproduce.expand(_profile(seeds=[0])), tmp_path)


def test_single_agent_params_default_to_the_profile_and_bad_ones_name_the_grid():
    grid = {"algos": ["drqn"], "prompts": ["none"], "tasks": ["spread-1"]}
    plan = reproduce.expand(_profile(params={"batch_size": 8}, single_agent=grid))
    assert plan.run("drqn/spread-1/seed0").params == (("batch_size", 8),)
    own = reproduce.expand(_profile(params={"hidden_dim": 8}, single_agent={**grid, "params": {"batch_size": 4}}))
    assert own.run("drqn/spread-1/seed0").params == (("batch_size", 4),)
    # A multi-agent run names its env_backend, the zoo config's when the profile does not set it.
    assert own.run("qmix/spread-3/seed0").params == (("hidden_dim", 8), ("env_backend", "vector"))
    with pytest.raises(ValueError, match=r"single_agent params \(default: the profile's params\) do not apply to drqn"):
        reproduce.expand(_profile(params={"hidden_dim": 8}, single_agent=grid))


def test_budget_override_keeps_report_steps_below_it():
    profile = reproduce.load_profile("quick").with_budget(7000)
    assert profile.report_steps == (5000, 7000)
    assert {run.budget for run in reproduce.expand(profile).runs} == {7000}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"bogus": 1}, "unknown keys ['bogus']"),
        ({"algos": ["qmix", "dqn"]}, "unknown ['dqn']"),
        ({"seeds": [0, 0]}, "distinct integers"),
        ({"report_steps": [500, 2000]}, "report_steps must be <= the budget 1000"),
        ({"random_episodes": 20}, "random_episodes must be >= 100"),
        ({"conf": "paper-eta"}, "conf 'paper-eta' has no qmix.yml"),
        ({"tasks": ["spread-3", "tig-3"]}, "tig"),
        ({"single_agent": {"algos": ["qmix"], "prompts": ["none"], "tasks": ["spread-1"]}}, "valid ones are ['drqn']"),
        ({"single_agent": {"algos": ["drqn"], "prompts": ["none"], "tasks": ["spread-3"]}}, "'spread-1', 'tag-1'"),
        ({"single_agent": {"algos": ["drqn"], "tasks": ["spread-1"]}}, "missing keys ['prompts']"),
        (
            {"tasks": ["spread-1"], "single_agent": {"algos": ["drqn"], "prompts": ["none"], "tasks": ["spread-1"]}},
            "tasks ['spread-1'] are also the main grid's tasks",
        ),
    ],
)
def test_bad_profiles_name_what_is_wrong(changes, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        _profile(**changes)


@pytest.mark.parametrize(
    ("param", "values", "message"),
    [
        ("prompt_config.switch_treshold", [0.1], "switch_treshold"),
        ("prompt_config.sample_width", [5], "prune_width=7 must be <= sample_width=5"),
        ("learning_rat", [0.1], "learning_rat"),
    ],
)
def test_bad_ablation_values_fail_before_any_run(param, values, message):
    ablation = {"title": "x", "algo": "qmix", "prompt": "tree", "task": "spread-3", "seeds": [0]}
    profile = _profile(ablations={"a": {**ablation, "param": param, "values": values}})
    with pytest.raises(ValueError, match=message):
        reproduce.expand(profile)


def test_param_values_round_trip_through_the_cli_parser():
    values = {"a": 0.0, "b": True, "c": None, "d": "gru", "e": 5e-05, "f": 10}
    items = [f"{k}:{reproduce.format_param_value(v)}" for k, v in values.items()]
    assert items[:4] == ["a:0.0", "b:true", "c:null", "d:gru"]
    assert parse_params(items) == values


# ---- run states ------------------------------------------------------------------------------------------


def _run_folder(results: Path, spec: reproduce.RunSpec, **changes) -> Path:
    folder = results / spec.root / spec.algo / f"{spec.task}_1"
    folder.mkdir(parents=True)
    settings = {
        "algo": spec.algo,
        "env": spec.task,
        "prompt": spec.prompt,
        "seed": spec.seed,
        "n_timesteps": spec.budget,
        "eval_freq": spec.eval_freq,
        "eval_episodes": spec.eval_episodes,
        "save_freq": spec.save_freq,
        "device": "cpu",
        "params": parse_params(spec.param_items),
    }
    write_run_config(folder, RunConfig(**{**settings, **changes}))
    return folder


def _evaluations(folder: Path, steps: list[int]) -> None:
    results = np.zeros((len(steps), 2))
    np.savez(folder / "evaluations.npz", timesteps=np.array(steps), results=results, ep_lengths=results + 25)


def test_inspect_run_tells_new_stale_resumable_and_complete_runs(tmp_path):
    spec = reproduce.expand(_profile(prompts=["none"])).runs[0]
    assert reproduce.inspect_run(spec, tmp_path) == reproduce.RunState("new")
    folder = _run_folder(tmp_path, spec)
    assert reproduce.inspect_run(spec, tmp_path) == reproduce.RunState("new", stale=folder)
    model, buffer = checkpoint_paths(folder, 500)
    model.parent.mkdir()
    model.write_bytes(b"")
    assert reproduce.inspect_run(spec, tmp_path).action == "new"  # a model without its replay buffer is no resume
    buffer.write_bytes(b"")
    assert reproduce.inspect_run(spec, tmp_path) == reproduce.RunState("resume", folder, 500)
    _evaluations(folder, [500, 1000])
    (folder / "model.zip").write_bytes(b"")
    assert reproduce.inspect_run(spec, tmp_path) == reproduce.RunState("complete", folder, 1000)


def test_inspect_run_refuses_folders_of_other_runs(tmp_path):
    spec = reproduce.expand(_profile(prompts=["none"])).runs[0]
    _run_folder(tmp_path, spec, n_timesteps=2000)
    with pytest.raises(ValueError, match="n_timesteps=2000 but the plan asks for 1000"):
        reproduce.inspect_run(spec, tmp_path)


def test_inspect_run_refuses_a_final_model_without_its_evaluations(tmp_path):
    spec = reproduce.expand(_profile(prompts=["none"])).runs[0]
    folder = _run_folder(tmp_path, spec)
    _evaluations(folder, [500])
    (folder / "model.zip").write_bytes(b"")
    with pytest.raises(ValueError, match="no evaluations up to step 1000"):
        reproduce.inspect_run(spec, tmp_path)


def test_a_results_folder_holds_one_plan(tmp_path):
    reproduce.write_plan(reproduce.expand(_profile()), tmp_path)
    reproduce.write_plan(reproduce.expand(_profile()), tmp_path)  # the same plan again is fine
    assert reproduce.load_plan(tmp_path).runs == reproduce.expand(_profile()).runs
    with pytest.raises(ValueError, match="holds another plan"):
        reproduce.write_plan(reproduce.expand(_profile(budget=2000)), tmp_path)


def test_runs_planned_or_trained_before_env_backend_existed_read_as_mpe2(tmp_path, capsys):
    plan = reproduce.expand(_profile(params={"env_backend": "mpe2"}))
    assert all(dict(run.params)["env_backend"] == "mpe2" for run in plan.runs)
    # An older plan.json: its runs name no env_backend; they were planned on mpe2 envs.
    old = plan.to_dict()
    for run in old["runs"]:
        del run["params"]["env_backend"]
    (tmp_path / "plan.json").write_text(json.dumps(old))
    reproduce.write_plan(plan, tmp_path)
    assert "runs unchanged; plan updated" in capsys.readouterr().out
    assert reproduce.load_plan(tmp_path).runs == plan.runs
    (tmp_path / "plan.json").write_text(json.dumps(old))
    assert reproduce.load_plan(tmp_path).runs == plan.runs
    with pytest.raises(ValueError, match=r"changes 4 of its runs"):  # the zoo config's vector backend
        reproduce.write_plan(reproduce.expand(_profile()), tmp_path)
    # An older run folder: no env_backend in its config.yml, neither in hyperparameters nor in params.
    results = tmp_path / "results"
    folder = _run_folder(results, plan.runs[0], params={})
    _evaluations(folder, [500, 1000])
    assert reproduce.inspect_run(plan.runs[0], results).action == "complete"
    with pytest.raises(
        ValueError, match=r"params=\{'env_backend': 'mpe2'\} but the plan asks for \{'env_backend': 'vector'"
    ):
        reproduce.inspect_run(reproduce.expand(_profile()).runs[0], results)


def test_dry_run_lists_the_runs_and_writes_nothing(tmp_path, capsys):
    results = tmp_path / "results"
    assert reproduce.main(["--profile", "smoke", "--results", str(results), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "7 runs planned, 7 selected, 0 complete, 7 to run" in out
    assert out.count("  new      ") == 7 and "--params batch_size:8" in out
    assert "train --algo drqn --env spread-1 --prompt tree" in out
    assert not results.exists()


def test_only_selects_runs_by_id():
    plan = reproduce.expand(reproduce.load_profile("smoke"))
    ids = [spec.run_id for spec in reproduce.select_runs(plan, ["iql"])]
    assert ids == ["iql/spread-3/seed0", "iql_tree/spread-3/seed0"]
    assert len(reproduce.select_runs(plan, ablations=False)) == 6


# ---- report arithmetic -----------------------------------------------------------------------------------


def test_threshold_is_ninety_percent_of_the_way_from_random_to_plain():
    assert report.threshold_return(-100.0, -50.0) == pytest.approx(-55.0)  # -100 + 0.9 * 50
    assert report.threshold_return(-79.0, -120.0) is None  # the plain learner is worse than random
    assert report.threshold_return(0.9, 1.0, plain_spread=0.7) is None  # better than random only by noise
    assert report.threshold_return(0.9, 2.0, plain_spread=0.7) == pytest.approx(1.89)


def test_steps_to_threshold_and_speedup():
    curve = report.SeedCurve(np.array([1000.0, 2000, 3000, 4000]), np.array([-90.0, -60, -54, -50]), np.zeros(4), 3)
    assert report.first_step_reaching(curve, -55.0) == 3000
    assert report.first_step_reaching(curve, -49.0) is None
    assert report.speedup(3000, 1000) == 3.0
    assert report.speedup(3000, None) is None


def test_values_at_takes_each_runs_latest_point_by_then():
    config = RunConfig("qmix", "spread-3", "none", 0, 10, 1, 1, 1, "cpu")
    a = RunCurve(Path("a"), config, np.array([500.0, 1000.0]), np.array([-3.0, -1.0]))
    b = RunCurve(Path("b"), config, np.array([1000.0]), np.array([-2.0]))
    assert report.values_at([a, b], 1000).tolist() == [-1.0, -2.0]
    assert report.values_at([a, b], 700).tolist() == [-3.0]
    assert report.mean_std(report.values_at([a, b], 1000)) == (-1.5, 0.5)


def test_formatting():
    assert [report.format_steps(s) for s in (600, 1200, 7500, 50_000, 800_000, None)] == [
        "600",
        "1.2k",
        "7.5k",
        "50k",
        "800k",
        "not reached",
    ]
    assert report.bold_best([(-2.0, 0.5), (-1.0, 0.25), None]) == ["-2.00 ± 0.50", "**-1.00 ± 0.25**", "–"]  # noqa: RUF001


def test_random_policy_is_cached(tmp_path):
    first = report.random_baselines(tmp_path, ["spread-3"], 100)
    assert -200 < first["spread-3"]["mean"] < -40 and first["spread-3"]["episodes"] == 100
    cached = json.loads((tmp_path / report.RANDOM_FILE).read_text())
    cached["spread-3"]["mean"] = 123.0  # a cached value is used as is
    (tmp_path / report.RANDOM_FILE).write_text(json.dumps(cached))
    assert report.random_baselines(tmp_path, ["spread-3"], 100)["spread-3"]["mean"] == 123.0


# ---- end to end --------------------------------------------------------------------------------------------


def test_smoke_grid_runs_skips_resumes_and_reports(tmp_path, capsys):
    results, out = tmp_path / "results", tmp_path / "docs" / "results.md"
    args = ["--profile", "smoke", "--results", str(results), "--jobs", "2", "--only", "qmix"]
    assert reproduce.main(args) == 0
    with (results / reproduce.RUNS_FILE).open() as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 3 and {row["returncode"] for row in rows} == {"0"}
    assert {row["end_step"] for row in rows} == {"1200"}
    assert all(float(row["cpu_s"]) > 0 for row in rows)
    summary = json.loads((results / reproduce.SUMMARY_FILE).read_text())
    assert summary["runs_complete"] == 3 and summary["total_wall_s"] > 0

    capsys.readouterr()
    assert reproduce.main(args) == 0  # everything is complete: nothing runs
    assert "3 complete, 0 to run" in capsys.readouterr().out
    # A run whose evaluations reach the budget stays complete without its model (committed result sets keep
    # only config.yml, progress.csv and evaluations.npz); one whose evaluations stop short is resumed.
    plan = reproduce.load_plan(results)
    spec = plan.run("qmix/spread-3/seed0")
    folder = reproduce.find_run_folder(results / spec.root, spec.task)
    (folder / "model.zip").unlink()
    assert reproduce.inspect_run(spec, results) == reproduce.RunState("complete", folder, 1200)
    evaluations = dict(np.load(folder / "evaluations.npz"))
    np.savez(folder / "evaluations.npz", **{key: value[:-1] for key, value in evaluations.items()})
    assert reproduce.inspect_run(spec, results) == reproduce.RunState("resume", folder, 1200)

    assert report.main(["--results", str(results), "--out", str(out)]) == 0
    assert json.loads((results / report.REPORT_FILE).read_text())["runs_used"] == 2  # complete runs only
    assert report.main(["--results", str(results), "--out", str(out), "--partial"]) == 0
    text = out.read_text()
    assert "**Table 1: QMIX**" in text and "## Steps to threshold" in text and "switch_threshold = 0.3" in text
    for name in ("eval", "train_return", "prompt_ratio", "ablations"):
        assert (out.parent / f"smoke_{name}.png").stat().st_size > 1000
    data = json.loads((results / report.REPORT_FILE).read_text())
    assert data["runs_used"] == 3 and data["methods"]["spread-3/iql/none"]["seeds"] == []
    (wall,) = [row for row in data["wall_clock"] if (row["algo"], row["prompt"]) == ("qmix", "tree")]
    assert wall["cpu_s_per_1k"][0] > 0 and wall["wall_overhead"] > 0 and wall["cpu_overhead"] > 0
    tree = data["methods"]["spread-3/qmix/tree"]
    assert tree["seeds"] == [0] and tree["prompt_ratio_curve"]["x"][-1] <= 1200

    # The collaborative controller at every checkpoint, beside the utility policy (which matches the log).
    assert collaborative.main(["--results", str(results)]) == 0
    rows = json.loads((results / collaborative.COLLABORATIVE_FILE).read_text())
    assert list(rows) == ["qmix_tree/spread-3/seed0"]
    tree_rows = rows["qmix_tree/spread-3/seed0"]
    assert tree_rows["steps"] == [600, 1200] and tree_rows["episodes"] == 20
    np.testing.assert_allclose(tree_rows["utility"], tree_rows["logged_utility"])
    assert all(0 < ratio <= 1 for ratio in tree_rows["prompted_ratio"])
    capsys.readouterr()
    assert collaborative.main(["--results", str(results)]) == 0  # nothing new to evaluate
    assert "qmix_tree" not in capsys.readouterr().out
    assert report.main(["--results", str(results), "--out", str(out), "--partial"]) == 0
    assert "## Collaborative controller" in out.read_text()
    assert (out.parent / "smoke_collaborative.png").stat().st_size > 1000


def test_smoke_single_agent_comparison_runs_into_the_same_report(tmp_path):
    results, out = tmp_path / "results", tmp_path / "docs" / "results.md"
    assert reproduce.main(["--profile", "smoke", "--results", str(results), "--jobs", "2", "--only", "drqn"]) == 0
    plan = reproduce.load_plan(results)
    for run_id in ("drqn/spread-1/seed0", "drqn_tree/spread-1/seed0"):
        spec = plan.run(run_id)
        assert reproduce.inspect_run(spec, results).action == "complete"
    assert report.main(["--results", str(results), "--out", str(out), "--partial"]) == 0
    text = out.read_text()
    assert "**Table 3: DRQN**" in text and "| spread-1 | 1.2k |" in text and "DRQN+tree" in text
    data = json.loads((results / report.REPORT_FILE).read_text())
    assert data["methods"]["spread-1/drqn/tree"]["seeds"] == [0]
    assert "spread-1" in data["random_policy"]
    (row,) = [row for row in data["steps_to_threshold"] if row["algo"] == "drqn"]
    assert row["task"] == "spread-1" and set(row["steps"]) == {"none", "tree"}
    # The single-agent runs have no collaborative-controller evaluation: nothing to evaluate, no error.
    assert collaborative.main(["--results", str(results)]) == 0
    assert not (results / collaborative.COLLABORATIVE_FILE).exists()


# ---- agent scaling ---------------------------------------------------------------------------------------


class _Work:
    def outer(self, x):
        return self.inner(x) + 1

    def inner(self, x):
        return x * 2


def test_section_timer_counts_nested_calls_once_and_uninstalls():
    timer = scaling.SectionTimer()
    timer.wrap(_Work, "outer", "learning")
    timer.wrap(_Work, "inner", "env")
    work = _Work()
    assert work.outer(3) == 7
    assert timer.seconds["learning"] > 0 and timer.seconds["env"] == 0  # inner ran inside outer: counted there
    assert work.inner(3) == 6
    assert timer.seconds["env"] > 0
    timer.uninstall()
    assert _Work.outer.__qualname__ == "_Work.outer" and "timed" not in repr(vars(_Work)["inner"])


def test_scaling_budgets_shrink_with_the_agents():
    assert [scaling.budget_for(n, 1.0) for n in (3, 5, 10, 20, 50)] == [10_000, 8_000, 5_000, 3_000, 1_500]
    assert scaling.budget_for(4, 0.5) == 4_000  # between two Ns: the larger N's budget
    assert scaling.budget_for(100, 1.0) == 1_500


def test_measure_times_every_part_of_a_prompted_run(tmp_path):
    params = {"prompt_config.warmup_episodes": 4, "batch_size": 4}
    row = scaling.measure(3, "tree", 300, eval_episodes=2, seed=0, params=params, folder=tmp_path)
    assert row["budget"] == 300 and row["eval_episodes"] == 2
    assert row["tree_nodes"] > 0 and 0 < row["prompt_ratio_last100"] <= 1
    parts = row["parts_cpu_s_per_1k"]
    assert set(parts) == {"env", "acting", "learning", "tree", "predictor", "other"}
    assert all(parts[p] > 0 for p in ("env", "acting", "learning", "tree", "predictor"))
    assert sum(parts.values()) == pytest.approx(row["cpu_s_per_1k"], rel=1e-6)
    plain = {**row, "prompt": "none", "cpu_s_per_1k": row["cpu_s_per_1k"] / 2, "tree_nodes": None}
    text = scaling.markdown([row, plain])
    assert "| 3 | QMIX+tree | 300 |" in text and "| 2.00x |" in text and "Where the training time goes" in text


@pytest.mark.slow
def test_scaling_sweep_runs_each_configuration_in_its_own_process(tmp_path):
    args = ["--out", str(tmp_path), "--agents", "3", "--prompts", "none", "tree", "--budget-scale", "0.04"]
    args += ["--eval-episodes", "2", "--params", "prompt_config.warmup_episodes:4", "batch_size:4"]
    assert scaling.main(args, echo=lambda line: None) == 0
    rows = json.loads((tmp_path / scaling.JSON_FILE).read_text())["rows"]
    assert [(row["prompt"], row["budget"]) for row in rows] == [("none", 400), ("tree", 400)]
    assert rows[0]["tree_nodes"] is None and rows[1]["tree_nodes"] > 0
    assert all(row["peak_rss_mb"] > 50 for row in rows)
    assert "| 3 | QMIX+tree | 400 |" in (tmp_path / scaling.MARKDOWN_FILE).read_text()


def test_report_scaling_section_embeds_the_tables_and_draws_cost_against_agents(tmp_path):
    rows = [
        {"n_agents": n, "prompt": prompt, "cpu_s_per_1k": n * k, "peak_rss_mb": 500.0 + n}
        for n in (3, 10)
        for prompt, k in (("none", 1.0), ("tree", 1.5))
    ]
    rows.append({"n_agents": 50, "prompt": "tree", "budget": 10, "error": "boom"})  # failed configs are left out
    (tmp_path / scaling.JSON_FILE).write_text(json.dumps({"rows": rows}))
    (tmp_path / scaling.MARKDOWN_FILE).write_text("| N | method |\n")
    text = report.scaling_section(tmp_path, tmp_path / "s.png")
    assert text.startswith("## Agent scaling") and "| N | method |" in text and "![agent scaling](s.png)" in text
    assert (tmp_path / "s.png").stat().st_size > 1000
    with pytest.raises(FileNotFoundError, match="run benchmarks/scaling.py"):
        report.scaling_section(tmp_path / "missing", tmp_path / "t.png")
