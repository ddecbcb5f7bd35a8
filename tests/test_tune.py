"""Tests of ``marl tune``: search spaces, pruning, the stored (resumable) study and the best entry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import optuna
import pytest

from marl.cli import main
from marl.experiment import make_model, nest_params
from marl.registry import MULTI_AGENT_ALGOS
from marl.run_folder import read_evaluations, read_run_config
from marl.tuning.cli import split_trials
from marl.tuning.spaces import suggest
from marl.tuning.study import (
    BEST_FILE,
    TuneSettings,
    base_max_depth,
    finished_trials,
    open_study,
    storage_url,
    train_trial,
)
from marl.zoo_config import default_conf_path, read_yaml

TUNE = ["tune", "--algo", "qmix", "--env", "spread-3", "-n", "600", "--eval-freq", "300", "--eval-episodes", "2"]


def _settings(algo: str = "qmix", env: str = "spread-3", prompt: str = "none", **changes) -> TuneSettings:
    values = dict(algo=algo, env=env, prompt=prompt, n_timesteps=600, seed=0, eval_freq=300, eval_episodes=2)
    values.update(changes)
    return TuneSettings(**values, conf=str(default_conf_path(algo)))


def test_split_trials_spreads_the_remaining_trials_over_at_most_jobs_workers():
    assert split_trials(7, 3) == [3, 2, 2]
    assert split_trials(2, 4) == [1, 1]
    assert split_trials(0, 2) == []


@pytest.mark.parametrize(
    ("algo", "env", "prompt"), [*((a, "spread-3", "tree") for a in MULTI_AGENT_ALGOS), ("drqn", "spread-1", "pool")]
)
def test_every_sampled_configuration_is_a_valid_run(algo, env, prompt):
    from marl.tuning.study import trial_config

    settings = _settings(algo, env, prompt)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        trial = study.ask()
        params = suggest(trial, algo, prompt, base_max_depth(settings))
        config = trial_config(settings, params)  # validated as marl train --params would
        assert config.hyperparameters["learning_rate"] == params["learning_rate"]
        assert config.hyperparameters["prompt_config"]["switch_threshold"] == params["prompt_config.switch_threshold"]
        study.tell(trial, 0.0)
    make_model(config)  # the constructor accepts the last one


#: The ``prompt_config`` fields a prompted QMIX study on a tree searches beyond the learner's.
SEARCHED_MECHANISMS = (
    "max_depth",
    "prompt_share",
    "prompt_data",
    "margin_loss",
    "rollin",
    "prefix_in_td",
    "value_bound",
)


@pytest.mark.parametrize(("env", "depths"), [("spread-3", {15, 25}), ("lbf-8x8-2p-2f-coop", {30, 50})])
def test_a_prompted_multi_agent_study_searches_the_learning_mechanisms_at_the_tasks_depth(env, depths):
    from marl.tuning.study import trial_config

    settings = _settings("qmix", env, "tree")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    seen: dict[str, set] = {}
    for _ in range(40):
        trial = study.ask()
        config = trial_config(settings, suggest(trial, "qmix", "tree", base_max_depth(settings)))
        prompt_config = config.hyperparameters["prompt_config"]
        for field in SEARCHED_MECHANISMS:
            seen.setdefault(field, set()).add(prompt_config[field])
        study.tell(trial, 0.0)
    assert seen["max_depth"] == depths
    assert seen["prompt_data"] == {"replay", "separate", "best"} and seen["rollin"] == {"switch", "random"}
    assert seen["prompt_share"] == {0.0, 0.5, 1.0} and seen["prefix_in_td"] == {True, False}
    assert 0.0 in seen["margin_loss"] and 0.0 in seen["value_bound"] and len(seen["value_bound"]) == 3


def test_a_prompted_trial_discounts_the_tree_as_its_learner_and_so_does_the_best_entry():
    from marl.tuning.study import best_entry

    settings = _settings("qmix", "spread-3", "tree")
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.RandomSampler(seed=0))
    for value in range(6):
        trial = study.ask()
        params = suggest(trial, "qmix", "tree", base_max_depth(settings))
        assert params["prompt_config.gamma"] == params["gamma"]
        study.tell(trial, float(value))
    entry = best_entry(study, settings)["spread-3"]
    assert entry["prompt_config"]["gamma"] == entry["gamma"] == study.best_trial.params["gamma"]
    assert "prompt_config.gamma" not in suggest(optuna.create_study().ask(), "qmix", "none", 0)


def test_pool_and_drqn_studies_leave_out_what_they_cannot_use():
    trial = optuna.create_study().ask()
    assert "prompt_config.value_bound" not in suggest(trial, "qmix", "pool", 25)
    drqn = suggest(optuna.create_study().ask(), "drqn", "pool", 25)
    assert "prompt_config.sample_width" in drqn and "prompt_config.margin_loss" not in drqn


def test_nest_params_groups_prompt_config_fields():
    nested = nest_params({"gamma": 0.95, "prompt_config.sample_width": 10, "prompt_config.prune_width": 5})
    assert nested == {"gamma": 0.95, "prompt_config": {"sample_width": 10, "prune_width": 5}}


def test_a_pruned_trial_stops_its_run_at_the_evaluation_that_pruned_it(tmp_path):
    study = optuna.create_study(direction="maximize", pruner=optuna.pruners.ThresholdPruner(lower=0.0))
    study.optimize(lambda trial: train_trial(trial, _settings(), tmp_path), n_trials=1)
    trial = study.trials[0]
    assert trial.state == optuna.trial.TrialState.PRUNED
    evaluations = read_evaluations(tmp_path / trial.user_attrs["run_folder"])
    assert evaluations.timesteps.tolist() == [300]  # stopped at its first evaluation (returns are below 0)
    assert trial.intermediate_values == {300: pytest.approx(float(evaluations.results.mean()))}


def test_a_stored_study_refuses_other_settings(tmp_path):
    url = storage_url(tmp_path, None)
    open_study(_settings(), url)
    with pytest.raises(ValueError, match=r"other settings: n_timesteps=600 \(now 900\)"):
        open_study(_settings(n_timesteps=900), url)


def test_tune_is_seeded_resumes_its_study_and_writes_a_best_entry_marl_train_accepts(tmp_path, capsys):
    assert main([*TUNE, "--n-trials", "2", "-f", str(tmp_path / "a")]) == 0
    assert main([*TUNE, "--n-trials", "2", "-f", str(tmp_path / "b")]) == 0
    studies = [optuna.load_study(study_name="marl-tune", storage=storage_url(tmp_path / d, None)) for d in "ab"]
    # Same seed, one worker: the same trials with the same returns.
    assert [(t.params, t.value) for t in studies[0].trials] == [(t.params, t.value) for t in studies[1].trials]
    # Again with more trials: only the missing one runs.
    assert main([*TUNE, "--n-trials", "3", "-f", str(tmp_path / "a")]) == 0
    assert "2 of 3 trials finished; 1 to run on 1 worker(s)" in capsys.readouterr().out
    study = optuna.load_study(study_name="marl-tune", storage=storage_url(tmp_path / "a", None))
    assert finished_trials(study) == 3
    best = read_yaml(tmp_path / "a" / BEST_FILE)
    assert list(best) == ["spread-3"]
    assert best["spread-3"]["learning_rate"] == study.best_trial.params["learning_rate"]
    assert best["spread-3"]["n_timesteps"] == 600  # the trials' budget, not the zoo config's full run
    # The shipped zoo config is named by its place in the package, in best.yml and the trials' config.yml.
    trial_config = read_run_config(tmp_path / "a" / study.best_trial.user_attrs["run_folder"])
    assert trial_config.conf == "marl/zoo_configs/qmix.yml"
    assert "base marl/zoo_configs/qmix.yml." in (tmp_path / "a" / BEST_FILE).read_text()
    # The entry is a zoo config: marl train trains the best trial's run with it.
    train = ["train", "--algo", "qmix", "--env", "spread-3", "--conf", str(tmp_path / "a" / BEST_FILE), "--seed", "0"]
    assert main([*train, "-n", "600", "--eval-freq", "300", "--eval-episodes", "2", "-f", str(tmp_path / "t")]) == 0
    trained = read_run_config(next((tmp_path / "t").glob("qmix/spread-3_*")))
    trial_run = read_run_config(tmp_path / "a" / study.best_trial.user_attrs["run_folder"])
    assert trained.hyperparameters == trial_run.hyperparameters
    best_run = read_evaluations(tmp_path / "a" / study.best_trial.user_attrs["run_folder"])
    assert np.array_equal(read_evaluations(next((tmp_path / "t").glob("qmix/spread-3_*"))).results, best_run.results)


def test_tune_errors_name_what_is_wrong(tmp_path, capsys):
    for argv, choice in (
        ([*TUNE, "--n-trials", "1", "-f", str(tmp_path), "--prompt", "forest"], "'forest'"),
        (["tune", "--algo", "dqn", "--env", "spread-3", "--n-trials", "1", "-f", str(tmp_path)], "'dqn'"),
    ):
        with pytest.raises(SystemExit, match="2"):  # a usage error, as argparse exits
            main(argv)
        assert f"invalid choice: {choice}" in capsys.readouterr().err
    assert main(["tune", "--algo", "qmix", "--env", "sprad-3", "--n-trials", "1", "-f", str(tmp_path)]) == 1
    assert "sprad-3" in capsys.readouterr().err
    assert main([*TUNE[:-4], "--eval-freq", "1000", "--n-trials", "1", "-f", str(tmp_path)]) == 1
    assert "--eval-freq 1000 > -n 600" in capsys.readouterr().err
    assert main([*TUNE, "--n-trials", "1", "-f", str(tmp_path), "--backend", "ray", "--ray-address", "auto"]) == 1
    assert "--backend ray on a cluster needs --storage" in capsys.readouterr().err
    assert main([*TUNE, "--n-trials", "1", "-f", str(tmp_path), "--ray-address", "auto"]) == 1
    assert "--ray-address needs --backend ray" in capsys.readouterr().err
    assert not Path(tmp_path / BEST_FILE).exists()


@pytest.mark.slow
def test_tune_runs_its_trials_as_ray_tasks(tmp_path):
    assert main([*TUNE, "--n-trials", "2", "-f", str(tmp_path), "--jobs", "2", "--backend", "ray"]) == 0
    study = optuna.load_study(study_name="marl-tune", storage=storage_url(tmp_path, None))
    assert finished_trials(study) == 2
    assert (tmp_path / BEST_FILE).is_file()
