"""Tests of ``marl bench``'s profiles, their expansion into a plan and the state of each run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from marl.bench.plan import RunSpec, expand, load_plan, resolved_hyperparameters, select_runs, write_plan
from marl.bench.profile import Profile, format_param_value, load_profile
from marl.bench.run_state import RunState, inspect_run
from marl.bench.runner import LOG_FILE, clear_run_folder
from marl.checkpointing import checkpoint_paths
from marl.cli import main
from marl.experiment import parse_params
from marl.run_folder import RunConfig, write_run_config
from marl.zoo_config import ZOO_CONFIG_DIR, conf_file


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
    return Profile.from_dict(data)


# ---- profiles and expansion --------------------------------------------------------------------------------


def test_quick_profile_expands_to_its_grid_and_shares_default_ablation_runs():
    plan = expand(load_profile("quick"))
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
    # The profile pins the committed runs' mpe2 envs; the single-agent grid names none (gymnasium envs).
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


def test_an_ablation_spelling_out_a_constructor_default_reuses_the_main_grid_runs():
    ablation = {"algo": "qmix", "prompt": "none", "task": "spread-3", "seeds": [0, 1]}
    profile = _profile(
        prompts=["none"],
        ablations={
            "norm": {**ablation, "title": "t", "param": "layer_norm", "values": [False, True]},
            "bootstrap": {**ablation, "title": "t", "param": "time_limit_bootstrap", "values": [True]},
        },
    )
    plan = expand(profile)
    main_runs = ["qmix/spread-3/seed0", "qmix/spread-3/seed1"]
    # layer_norm and time_limit_bootstrap are in no zoo config: their defaults are the constructor's.
    assert dict(plan.ablations["norm"])[False] == main_runs
    assert dict(plan.ablations["bootstrap"])[True] == main_runs
    assert dict(plan.ablations["norm"])[True] == [
        "qmix/spread-3/layer_norm=true/seed0",
        "qmix/spread-3/layer_norm=true/seed1",
    ]
    assert len(plan.runs) == 4


def test_paper_profile_has_five_seeds_and_the_full_budget():
    plan = expand(load_profile("paper"))
    assert len(plan.runs) == 3 * 2 * 3 * 5 + (5 + 4 + 1 + 1) * 5 + 3 * 5
    assert {run.budget for run in plan.runs} == {800_000}
    assert plan.profile.report_steps == (5000, 50_000, 300_000, 700_000, 800_000)


def test_paper_era_profile_trains_every_multi_agent_run_with_its_own_zoo_configs(tmp_path):
    plan = expand(load_profile("paper-era"))
    # 2 algos x 3 modes x 2 tasks x 3 seeds, the preset `ours` as a fourth method (tree) for each pair, and QMIX
    # (plain, tree) with the 2-layer hypernetwork on spread-3, and the plain runs with a terminal time limit.
    assert len(plan.runs) == 36 + 12 + 6 + 12
    assert dict(plan.ablations["time_limit_iql_reference5"])[True] == plan.methods["reference-5/iql/none"]
    assert {run.conf for run in plan.runs} == {"paper-era"}
    ours = plan.run(dict(plan.ablations["ours_iql_reference5"])["ours"][0])
    args = ours.train_args(tmp_path)
    # The shipped config by its place in the package (found from any folder), the run folder itself.
    assert args[args.index("--conf") + 1] == "marl/zoo_configs/paper-era/iql.yml"
    assert conf_file("marl/zoo_configs/paper-era/iql.yml") == ZOO_CONFIG_DIR / "paper-era" / "iql.yml"
    assert args[args.index("--run-folder") + 1] == str(tmp_path / ours.root) and "-f" not in args
    assert ours.params == (("prompt_config.preset", "ours"), ("env_backend", "vector"))
    # The paper preset is the main grid's tree run, and the conf's values are what the runs resolve to.
    assert dict(plan.ablations["ours_qmix_spread3"])["paper"] == plan.methods["spread-3/qmix/tree"]
    resolved = resolved_hyperparameters("qmix", "none", "spread-3", (), "paper-era")
    assert (resolved["optimizer"], resolved["n_envs"], resolved["standardise_rewards"]) == ("rmsprop", 8, False)
    # The conf travels through plan.json; a plan without one (every older one) reads as the top-level configs.
    write_plan(plan, tmp_path)
    assert load_plan(tmp_path) == plan
    assert "conf" not in expand(_profile()).to_dict()["runs"][0]


def test_a_grown_profile_keeps_the_results_of_the_old_one(tmp_path, capsys):
    smaller = expand(_profile())
    write_plan(smaller, tmp_path)
    grown = expand(_profile(single_agent={"algos": ["drqn"], "prompts": ["none"], "tasks": ["spread-1"]}))
    write_plan(grown, tmp_path)
    assert "2 new runs; plan updated" in capsys.readouterr().out
    assert load_plan(tmp_path).methods["spread-1/drqn/none"] == ["drqn/spread-1/seed0", "drqn/spread-1/seed1"]
    # A plan that changes or drops runs of the folder's plan is refused, naming them.
    with pytest.raises(ValueError, match=r"changes 4 of its runs \(qmix/spread-3/seed0, "):
        write_plan(expand(_profile(eval_freq=250)), tmp_path)
    with pytest.raises(ValueError, match=r"drops 4 of its runs \(qmix/spread-3/seed1, qmix_tree/spread-3/seed1, "):
        write_plan(expand(_profile(seeds=[0])), tmp_path)


def test_single_agent_params_default_to_the_profile_and_bad_ones_name_the_grid():
    grid = {"algos": ["drqn"], "prompts": ["none"], "tasks": ["spread-1"]}
    plan = expand(_profile(params={"batch_size": 8}, single_agent=grid))
    assert plan.run("drqn/spread-1/seed0").params == (("batch_size", 8),)
    own = expand(_profile(params={"hidden_dim": 8}, single_agent={**grid, "params": {"batch_size": 4}}))
    assert own.run("drqn/spread-1/seed0").params == (("batch_size", 4),)
    # A multi-agent run names its env_backend, the zoo config's when the profile does not set it.
    assert own.run("qmix/spread-3/seed0").params == (("hidden_dim", 8), ("env_backend", "vector"))
    with pytest.raises(ValueError, match=r"single_agent params \(default: the profile's params\) do not apply to drqn"):
        expand(_profile(params={"hidden_dim": 8}, single_agent=grid))


def test_budget_override_keeps_report_steps_below_it():
    profile = load_profile("quick").with_budget(7000)
    assert profile.report_steps == (5000, 7000)
    assert {run.budget for run in expand(profile).runs} == {7000}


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
        ({"params": {"env_kwargs.episode_limit": 50}}, "params: env_kwargs.episode_limit changes the task"),
        ({"params": {"env_kwargs": {"episode_limit": 50}}}, "params: env_kwargs changes the task"),
        (
            {
                "ablations": {
                    "a": {
                        "title": "x",
                        "algo": "qmix",
                        "prompt": "tree",
                        "task": "spread-3",
                        "seeds": [0],
                        "param": "env_kwargs.reward",
                        "values": ["mean"],
                    }
                }
            },
            "ablation 'a': env_kwargs.reward changes the task",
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
        expand(profile)


def test_param_values_round_trip_through_the_cli_parser():
    values = {"a": 0.0, "b": True, "c": None, "d": "gru", "e": 5e-05, "f": 10}
    items = [f"{k}:{format_param_value(v)}" for k, v in values.items()]
    assert items[:4] == ["a:0.0", "b:true", "c:null", "d:gru"]
    assert parse_params(items) == values


# ---- run states ------------------------------------------------------------------------------------------


def _run_folder(results: Path, spec: RunSpec, **changes) -> Path:
    folder = results / spec.root / spec.algo / f"{spec.task}_1"
    folder.mkdir(parents=True)
    write_run_config(folder, RunConfig(**{**spec.run_settings, "device": "cpu", **changes}))
    return folder


def _evaluations(folder: Path, steps: list[int]) -> None:
    results = np.zeros((len(steps), 2))
    np.savez(folder / "evaluations.npz", timesteps=np.array(steps), results=results, ep_lengths=results + 25)


def test_inspect_run_tells_new_stale_resumable_and_complete_runs(tmp_path):
    spec = expand(_profile(prompts=["none"])).runs[0]
    assert inspect_run(spec, tmp_path) == RunState("new")
    folder = _run_folder(tmp_path, spec)
    assert inspect_run(spec, tmp_path) == RunState("new", stale=folder)
    model, buffer = checkpoint_paths(folder, 500)
    model.parent.mkdir()
    model.write_bytes(b"")
    assert inspect_run(spec, tmp_path).action == "new"  # a model without its replay buffer is no resume
    buffer.write_bytes(b"")
    assert inspect_run(spec, tmp_path) == RunState("resume", folder, 500)
    _evaluations(folder, [500, 1000])
    (folder / "model.zip").write_bytes(b"")
    assert inspect_run(spec, tmp_path) == RunState("complete", folder, 1000)


def test_a_stale_run_folder_is_cleared_but_for_its_log(tmp_path):
    spec = expand(_profile(prompts=["none"])).runs[0]
    root = tmp_path / spec.root
    root.mkdir(parents=True)
    write_run_config(root, RunConfig(**{**spec.run_settings, "device": "cpu"}))
    (root / "checkpoints").mkdir()
    (root / LOG_FILE).write_text("the first attempt\n")
    assert inspect_run(spec, tmp_path) == RunState("new", stale=root)
    clear_run_folder(root, keep=root / LOG_FILE)
    assert [path.name for path in root.iterdir()] == [LOG_FILE]
    old = _run_folder(tmp_path / "old", spec)  # a set made before: the run folder below the run's root
    clear_run_folder(old, keep=tmp_path / "old" / spec.root / LOG_FILE)
    assert not old.exists()


def test_inspect_run_refuses_folders_of_other_runs(tmp_path):
    spec = expand(_profile(prompts=["none"])).runs[0]
    _run_folder(tmp_path, spec, n_timesteps=2000)
    with pytest.raises(ValueError, match="n_timesteps=2000 but the plan asks for 1000"):
        inspect_run(spec, tmp_path)


def test_plain_runs_are_shared_by_profiles_that_differ_only_in_prompt_config(tmp_path):
    def first_runs(**params) -> tuple[RunSpec, RunSpec]:
        runs = expand(_profile(seeds=[0], params=params)).runs
        return next(r for r in runs if r.prompt == "none"), next(r for r in runs if r.prompt == "tree")

    for spec in first_runs(**{"prompt_config.preset": "ours"}):
        _evaluations(_run_folder(tmp_path, spec), [500, 1000])
    plain, prompted = first_runs(**{"prompt_config.preset": "paper"})
    assert inspect_run(plain, tmp_path).action == "complete"
    with pytest.raises(ValueError, match="but the plan asks for"):
        inspect_run(prompted, tmp_path)
    with pytest.raises(ValueError, match="learning_rate"):  # a plain run's own hyperparameters still count
        inspect_run(first_runs(learning_rate=0.1)[0], tmp_path)


def test_inspect_run_refuses_a_final_model_without_its_evaluations(tmp_path):
    spec = expand(_profile(prompts=["none"])).runs[0]
    folder = _run_folder(tmp_path, spec)
    _evaluations(folder, [500])
    (folder / "model.zip").write_bytes(b"")
    with pytest.raises(ValueError, match="no evaluations up to step 1000"):
        inspect_run(spec, tmp_path)


def test_a_results_folder_holds_one_plan(tmp_path):
    write_plan(expand(_profile()), tmp_path)
    write_plan(expand(_profile()), tmp_path)  # the same plan again is fine
    assert load_plan(tmp_path).runs == expand(_profile()).runs
    with pytest.raises(ValueError, match="holds another plan"):
        write_plan(expand(_profile(budget=2000)), tmp_path)


def test_runs_planned_or_trained_before_env_backend_existed_read_as_mpe2(tmp_path, capsys):
    plan = expand(_profile(params={"env_backend": "mpe2"}))
    assert all(dict(run.params)["env_backend"] == "mpe2" for run in plan.runs)
    # An older plan.json: its runs name no env_backend; they were planned on mpe2 envs.
    old = plan.to_dict()
    for run in old["runs"]:
        del run["params"]["env_backend"]
    (tmp_path / "plan.json").write_text(json.dumps(old))
    write_plan(plan, tmp_path)
    assert "runs unchanged; plan updated" in capsys.readouterr().out
    assert load_plan(tmp_path).runs == plan.runs
    (tmp_path / "plan.json").write_text(json.dumps(old))
    assert load_plan(tmp_path).runs == plan.runs
    with pytest.raises(ValueError, match=r"changes 4 of its runs"):  # the zoo config's vector backend
        write_plan(expand(_profile()), tmp_path)
    # An older run folder: no env_backend in its config.yml, neither in hyperparameters nor in params.
    results = tmp_path / "results"
    folder = _run_folder(results, plan.runs[0], params={})
    _evaluations(folder, [500, 1000])
    assert inspect_run(plan.runs[0], results).action == "complete"
    with pytest.raises(
        ValueError, match=r"params=\{'env_backend': 'mpe2'\} but the plan asks for \{'env_backend': 'vector'"
    ):
        inspect_run(expand(_profile()).runs[0], results)


def test_dry_run_lists_the_runs_and_writes_nothing(tmp_path, capsys):
    results = tmp_path / "results"
    assert main(["bench", "--profile", "smoke", "--results", str(results), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "7 runs planned, 7 selected, 0 complete, 7 to run" in out
    assert out.count("  new      ") == 7 and "--params batch_size:8" in out
    assert "train --algo drqn --env spread-1 --prompt tree" in out
    assert not results.exists()


def test_dry_run_needs_no_results_folder_and_names_configs_from_any_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # outside the repository: the plan's paths do not depend on the current folder
    assert main(["bench", "--profile", "smoke", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "7 to run" in out and "--run-folder RESULTS/raw/qmix/spread-3/seed0 " in out
    assert "--conf marl/zoo_configs/qmix.yml" in out and "--conf zoo_configs/" not in out
    assert main(["bench", "--profile", "smoke"]) == 1
    assert "marl bench needs --results DIR" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_only_selects_runs_by_id():
    plan = expand(load_profile("smoke"))
    ids = [spec.run_id for spec in select_runs(plan, ["iql"])]
    assert ids == ["iql/spread-3/seed0", "iql_tree/spread-3/seed0"]
    assert len(select_runs(plan, ablations=False)) == 6
