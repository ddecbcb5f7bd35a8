"""The ``marl`` command line: train (every algo x prompt mode), resume, eval, plot, zoo configs, bad inputs."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
import torch as th
import yaml

from marl import QMIX, VDN, MultiAgentAlgorithm, evaluate
from marl.callbacks import EVAL_SEED_OFFSET
from marl.cli import main
from marl.experiment import parse_params, resolve_run_config
from marl.plotting import RunCurve, aggregate
from marl.reference_eval import heuristic_returns, random_returns
from marl.registry import ALGOS
from marl.run_folder import (
    AppendingCSVOutputFormat,
    Evaluations,
    RunConfig,
    create_run_folder,
    read_evaluations,
    read_progress,
    read_run_config,
    truncate_progress,
    write_run_config,
)
from marl.zoo_config import default_conf_path, read_yaml, resolve_hyperparameters
from sb3_ctx.drqn import DRQN, PromptedDRQN
from sb3_ctx.prompting.config import PromptConfig

# Small networks and a prompting lifecycle that runs within a few hundred steps.
TINY = ["batch_size:4", "hidden_dim:8", "buffer_size:50"]
TINY_PROMPT = [
    "prompt_config.warmup_episodes:2",
    "prompt_config.predictor_train_interval:50",
    "prompt_config.build_trajectories:8",
    "prompt_config.cluster_trajectories:8",
    "prompt_config.n_routes:4",
    "prompt_config.predictor_epochs:1",
    "prompt_config.predictor_hidden_dim:8",
]
ZOO_TASKS = ("default", "spread-1", "spread-3", "tag-3", "reference-2", "reference-5")


def run(argv: list[str]) -> int:
    """``marl`` in-process; argparse's usage errors come back as their exit status."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return int(exit_.code or 0)


def train(root: Path, algo: str = "qmix", prompt: str = "none", seed: int = 0, verbose: int = 0) -> int:
    """A 200-step run evaluated and checkpointed every 100 steps."""
    argv = ["train", "--algo", algo, "--env", "spread-3", "--prompt", prompt, "--seed", str(seed), "-n", "200"]
    argv += ["--eval-freq", "100", "--eval-episodes", "2", "--save-freq", "100", "-f", str(root)]
    argv += ["--verbose", str(verbose)]
    return run([*argv, "--params", *TINY, *TINY_PROMPT])


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """Two plain QMIX seeds and one QMIX+tree run under one log folder."""
    root = tmp_path_factory.mktemp("logs")
    for prompt, seed in (("none", 0), ("none", 1), ("tree", 0)):
        assert train(root, "qmix", prompt, seed) == 0
    return root


# ---- train -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("prompt", ["none", "tree", "pool"])
@pytest.mark.parametrize("algo", ["qmix", "iql", "vdn"])
def test_train_writes_a_complete_run_folder(tmp_path, capsys, algo, prompt):
    assert train(tmp_path, algo, prompt, verbose=1) == 0
    folder = tmp_path / (algo if prompt == "none" else f"{algo}_{prompt}") / "spread-3_1"
    config = yaml.safe_load((folder / "config.yml").read_text())
    assert (config["algo"], config["env"], config["prompt"], config["seed"], config["n_timesteps"]) == (
        algo,
        "spread-3",
        prompt,
        0,
        200,
    )
    assert config["hyperparameters"]["batch_size"] == 4 and config["hyperparameters"]["hidden_dim"] == 8
    assert config["conf"] == f"marl/zoo_configs/{algo}.yml"  # the shipped config, by its place in the package
    # The prompt config is recorded (in full) only for prompted runs; for plain ones it is not used.
    assert ("prompt_config" in config["hyperparameters"]) == (prompt != "none")
    if prompt != "none":
        assert config["hyperparameters"]["prompt_config"]["warmup_episodes"] == 2
        assert config["hyperparameters"]["prompt_config"]["sample_width"] == 15  # Table 3 from the zoo config

    progress = read_progress(folder)
    assert ("prompt/ratio" in progress) == (prompt != "none")
    if prompt != "none":
        assert np.nanmax(progress["prompt/ratio"]) > 0.0  # the predictor drove some training steps
    assert list(folder.glob("events.out.tfevents.*"))

    evaluations = read_evaluations(folder)
    assert evaluations.timesteps.tolist() == [100, 200]
    assert evaluations.results.shape == (2, 2) and np.all(evaluations.ep_lengths == 25)

    model = MultiAgentAlgorithm.load(folder / "model.zip")
    assert type(model).__name__ == algo.upper()
    assert model.num_timesteps == 200 and model.prompt == (None if prompt == "none" else prompt)
    checkpoints = sorted(path.name for path in (folder / "checkpoints").iterdir())
    newest = ["rl_model_replay_buffer_200_steps.pkl", "rl_model_training_state_200_steps.pkl"]
    assert checkpoints == ["rl_model_100_steps.zip", "rl_model_200_steps.zip", *newest]
    assert (folder / "best_model.zip").is_file()
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith(f"marl: {algo.upper()}")
    # At --verbose 1 each evaluation of a prompted run also says how much the predictor drove in training.
    ratios = [line for line in lines if line.startswith("Prompted steps: ")]
    assert len(ratios) == (0 if prompt == "none" else 2) and all("% of training steps" in line for line in ratios)


def test_env_kwargs_set_from_the_command_line_reach_training_evaluation_and_rendering(tmp_path, capsys):
    argv = ["train", "--algo", "qmix", "--env", "spread-3", "--seed", "0", "-n", "100", "-f", str(tmp_path)]
    argv += ["--eval-freq", "100", "--eval-episodes", "2", "--params", *TINY, "env_kwargs.episode_limit:10"]
    assert run(argv) == 0
    folder = tmp_path / "qmix" / "spread-3_1"
    assert read_run_config(folder).hyperparameters["env_kwargs"] == {"episode_limit": 10}
    assert np.all(read_evaluations(folder).ep_lengths == 10)
    gif = tmp_path / "episode.gif"
    assert run(["eval", str(folder), "--episodes", "1", "--render", str(gif)]) == 0
    out = capsys.readouterr().out
    assert "(length 10.0)" in out and "(11 frames)" in out  # the reset frame and one per step of the episode


DRQN_TINY = ["learning_starts:50", "batch_size:4", "buffer_size:2500", "policy_kwargs:{hidden_dim: 8}"]


@pytest.mark.parametrize("prompt", ["none", "tree"])
def test_train_and_eval_drqn_into_the_same_run_folders(tmp_path, capsys, prompt):
    argv = ["train", "--algo", "drqn", "--env", "spread-1", "--prompt", prompt, "--seed", "0", "-n", "300"]
    argv += ["--eval-freq", "150", "--eval-episodes", "3", "--save-freq", "150", "-f", str(tmp_path), "--verbose", "0"]
    argv += ["--params", *DRQN_TINY, "prompt_config.warmup_episodes:2", "prompt_config.predictor_train_interval:50"]
    assert run(argv) == 0
    folder = tmp_path / ("drqn" if prompt == "none" else f"drqn_{prompt}") / "spread-1_1"
    config = yaml.safe_load((folder / "config.yml").read_text())
    assert (config["algo"], config["prompt"]) == ("drqn", prompt)
    assert ("prompt_config" in config["hyperparameters"]) == (prompt != "none")
    evaluations = read_evaluations(folder)
    assert evaluations.timesteps.tolist() == [150, 300] and evaluations.results.shape == (2, 3)
    checkpoints = sorted(path.name for path in (folder / "checkpoints").iterdir())
    newest = ["rl_model_replay_buffer_300_steps.pkl", "rl_model_training_state_300_steps.pkl"]
    assert checkpoints == ["rl_model_150_steps.zip", "rl_model_300_steps.zip", *newest]
    progress = read_progress(folder)
    assert progress["time/total_timesteps"][-1] == 300 and ("prompt/ratio" in progress) == (prompt != "none")
    if prompt != "none":
        assert np.nanmax(progress["prompt/ratio"]) > 0.0  # the predictor drove some training steps
    model_class = DRQN if prompt == "none" else PromptedDRQN
    assert type(model_class.load(folder / "model.zip")) is model_class
    # The last evaluation and `marl eval` of the final model replay the same seeds greedily.
    capsys.readouterr()
    gif = tmp_path / "episode.gif"
    assert run(["eval", str(folder), "--episodes", "3", "--render", str(gif)]) == 0
    out = capsys.readouterr().out
    printed = float(out.split("return ")[1].split(" ±")[0])
    assert printed == pytest.approx(evaluations.results[-1].mean(), abs=0.005)
    assert "(26 frames)" in out and gif.read_bytes()[:6] == b"GIF89a"  # the reset frame and one per step


def test_drqn_trains_on_the_vector_backend_from_the_command_line(tmp_path):
    # Three envs on either backend play the same episodes, so the runs learn alike; evaluations (on the
    # gymnasium env) come every 150 env steps whatever n_envs, and the checkpoint resumes exactly.
    evaluations = {}
    for backend in ("gymnasium", "vector"):
        argv = ["train", "--algo", "drqn", "--env", "spread-1", "--seed", "0", "-n", "300", "--n-envs", "3"]
        argv += ["--eval-freq", "150", "--eval-episodes", "2", "--save-freq", "150", "-f", str(tmp_path / backend)]
        assert run([*argv, "--verbose", "0", "--params", *DRQN_TINY, "train_freq:4", f"env_backend:{backend}"]) == 0
        folder = tmp_path / backend / "drqn" / "spread-1_1"
        assert read_run_config(folder).hyperparameters["env_backend"] == backend
        assert DRQN.load(folder / "model.zip").n_envs == 3
        evaluations[backend] = read_evaluations(folder)
    assert evaluations["vector"].timesteps.tolist() == evaluations["gymnasium"].timesteps.tolist() == [150, 300]
    np.testing.assert_allclose(evaluations["vector"].results, evaluations["gymnasium"].results, atol=1e-4)


@pytest.mark.parametrize("backend", ["gymnasium", "vector"])
def test_drqn_env_kwargs_reach_training_evaluation_and_rendering(tmp_path, capsys, backend):
    argv = ["train", "--algo", "drqn", "--env", "spread-1", "--seed", "0", "-n", "200", "-f", str(tmp_path)]
    argv += ["--eval-freq", "100", "--eval-episodes", "2", "--verbose", "0"]
    argv += ["--params", *DRQN_TINY, f"env_backend:{backend}", "env_kwargs.episode_limit:10"]
    assert run(argv) == 0
    folder = tmp_path / "drqn" / "spread-1_1"
    assert read_run_config(folder).hyperparameters["env_kwargs"] == {"episode_limit": 10}
    assert np.all(read_evaluations(folder).ep_lengths == 10)
    assert read_progress(folder)["rollout/ep_len_mean"][-1] == 10  # the training episodes too
    gif = tmp_path / "episode.gif"
    assert run(["eval", str(folder), "--episodes", "1", "--render", str(gif)]) == 0
    out = capsys.readouterr().out
    assert "(length 10.0)" in out and "(11 frames)" in out


def test_resume_a_drqn_run(tmp_path, capsys, monkeypatch):
    original_train = DRQN.train

    def interrupted_train(self, *args, **kwargs):
        if self.num_timesteps >= 150:
            raise KeyboardInterrupt
        return original_train(self, *args, **kwargs)

    monkeypatch.setattr(DRQN, "train", interrupted_train)
    argv = ["train", "--algo", "drqn", "--env", "spread-1", "--seed", "1", "-n", "300", "-f", str(tmp_path)]
    argv += ["--eval-freq", "100", "--eval-episodes", "2", "--save-freq", "100", "--verbose", "0"]
    assert run([*argv, "--params", *DRQN_TINY]) == 130
    folder = tmp_path / "drqn" / "spread-1_1"
    monkeypatch.setattr(DRQN, "train", original_train)
    assert run(["train", "--resume", str(folder)]) == 0
    assert DRQN.load(folder / "model.zip").num_timesteps >= 300
    assert read_evaluations(folder).timesteps.tolist() == [100, 200, 300]


def test_next_run_gets_the_next_index(runs):
    assert sorted(path.name for path in (runs / "qmix").iterdir()) == ["spread-3_1", "spread-3_2"]
    assert yaml.safe_load((runs / "qmix" / "spread-3_2" / "config.yml").read_text())["seed"] == 1


def test_create_run_folder_counts_from_the_largest_index(tmp_path):
    for name in ("spread-3_1", "spread-3_3", "tag-3_7", "spread-3_x"):
        (tmp_path / "qmix_pool" / name).mkdir(parents=True)
    assert create_run_folder(tmp_path, "qmix", "pool", "spread-3").name == "spread-3_4"
    assert create_run_folder(tmp_path, "iql", "none", "tag-3") == tmp_path / "iql" / "tag-3_1"


def test_resume_continues_timesteps_and_keeps_the_replay_buffer(tmp_path, capsys, monkeypatch):
    original_train = MultiAgentAlgorithm.train

    def interrupted_train(self):
        if self.num_timesteps >= 200:
            raise KeyboardInterrupt
        return original_train(self)

    monkeypatch.setattr(MultiAgentAlgorithm, "train", interrupted_train)
    argv = ["train", "--algo", "vdn", "--env", "spread-3", "--seed", "3", "-n", "400", "-f", str(tmp_path)]
    argv += ["--eval-freq", "100", "--eval-episodes", "2", "--save-freq", "100", "--verbose", "0", "--params", *TINY]
    assert run(argv) == 130
    folder = tmp_path / "vdn" / "spread-3_1"
    assert "marl train --resume" in capsys.readouterr().err
    assert not (folder / "model.zip").exists()
    stopped = max(int(path.name.split("_")[-2]) for path in (folder / "checkpoints").glob("rl_model_replay_*"))
    assert stopped >= 200

    monkeypatch.setattr(MultiAgentAlgorithm, "train", original_train)
    assert run(["train", "--resume", str(folder)]) == 0
    assert f"at step {stopped} of 400" in capsys.readouterr().out
    model = VDN.load(folder / "model.zip")
    assert model.num_timesteps == 400
    # The resumed run starts from the saved buffer: every episode of the whole run is in it.
    buffers = list((folder / "checkpoints").glob("rl_model_replay_buffer_*"))
    assert [path.name for path in buffers] == ["rl_model_replay_buffer_400_steps.pkl"]
    model.load_replay_buffer(buffers[0])
    assert model.replay_buffer.n_added == 400 // 25
    assert read_evaluations(folder).timesteps.tolist() == [100, 200, 300, 400]
    steps = read_progress(folder)["time/total_timesteps"]
    assert steps[-1] == 400 and np.all(np.diff(steps) >= 0) and steps.min() <= stopped
    # A finished run has nothing left to resume.
    assert run(["train", "--resume", str(folder)]) == 0
    assert "nothing to resume" in capsys.readouterr().out


# ---- eval and plot ---------------------------------------------------------------------------------------


def test_eval_prints_the_return_and_writes_a_gif(runs, tmp_path, capsys):
    folder = runs / "qmix_tree" / "spread-3_1"
    gif = tmp_path / "episode.gif"
    assert run(["eval", str(folder), "--episodes", "3", "--render", str(gif)]) == 0
    out = capsys.readouterr().out
    printed = float(out.split("return ")[1].split(" ±")[0])
    expected, _ = evaluate(QMIX.load(folder / "model.zip"), n_episodes=3, seed=0 + EVAL_SEED_OFFSET)
    assert printed == pytest.approx(expected.mean(), abs=0.005)
    frames = iio.imread(gif, index=None)
    assert frames.ndim == 4 and frames.shape[0] > 1 and frames.shape[-1] == 3


@pytest.mark.parametrize(("policy", "reference"), [("heuristic", heuristic_returns), ("random", random_returns)])
def test_eval_a_reference_policy_prints_its_return_on_the_reports_episodes(capsys, policy, reference):
    assert run(["eval", "--policy", policy, "--env", "spread-3", "--episodes", "4", "--seed", "7"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{policy} policy on spread-3: return ") and "over 4 episodes (seeds 7..10)" in out
    mean, std = (float(x) for x in out.split("return ")[1].split(" over")[0].split(" ± "))
    expected = reference("spread-3", 4, 7)
    assert (mean, std) == (pytest.approx(expected.mean(), abs=0.005), pytest.approx(expected.std(), abs=0.005))


def test_eval_heuristic_defaults_to_the_seeds_the_reports_use(capsys):
    assert run(["eval", "--policy", "heuristic", "--env", "spread-3", "--episodes", "2"]) == 0
    assert f"(seeds {EVAL_SEED_OFFSET}..{EVAL_SEED_OFFSET + 1})" in capsys.readouterr().out


def test_eval_collaborative_controller(runs, capsys):
    folder = runs / "qmix_tree" / "spread-3_1"
    assert run(["eval", str(folder), "--episodes", "3", "--controller", "collaborative"]) == 0
    out = capsys.readouterr().out
    printed = float(out.split("return ")[1].split(" ±")[0])
    model = QMIX.load(folder / "model.zip")
    expected, _ = evaluate(model, n_episodes=3, seed=EVAL_SEED_OFFSET, controller="collaborative")
    assert "collaborative controller" in out and printed == pytest.approx(expected.mean(), abs=0.005)
    assert run(["eval", str(runs / "qmix" / "spread-3_1"), "--controller", "collaborative"]) == 1
    assert "trained without prompting" in capsys.readouterr().err


@pytest.mark.parametrize("choice", ["best", "last"])
def test_eval_other_models(runs, capsys, choice):
    assert run(["eval", str(runs / "qmix" / "spread-3_1"), "--episodes", "2", "--model", choice]) == 0
    expected = "best_model.zip" if choice == "best" else "rl_model_200_steps.zip"
    assert expected in capsys.readouterr().out


def test_plot_groups_runs_from_globs_and_folders(runs, tmp_path, capsys):
    output = tmp_path / "curves.png"
    assert run(["plot", str(runs / "qmix" / "spread-3_*"), str(runs / "qmix_tree"), "-o", str(output)]) == 0
    assert output.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = capsys.readouterr().out
    assert "QMIX on spread-3: 2 run(s)" in out and "QMIX+tree on spread-3: 1 run(s)" in out
    assert run(["plot", str(runs), "--x", "episodes", "-o", str(tmp_path / "episodes.png"), "--title", "t"]) == 0
    assert "at 8 episodes" in capsys.readouterr().out  # 200 steps of 25-step episodes


def test_aggregate_interpolates_on_the_common_range():
    config = RunConfig("qmix", "spread-3", "none", 0, 300, 100, 2, 0, "cpu")
    first = RunCurve(Path("a"), config, np.array([100.0, 200.0, 300.0]), np.array([1.0, 2.0, 3.0]))
    second = RunCurve(Path("b"), config, np.array([150.0, 300.0]), np.array([10.0, 20.0]))
    grid, mean, std = aggregate([first, second])
    # On [150, 300]: first is 1.5, 2, 3; second is 10, 10 + 10 * 50/150, 20.
    assert grid.tolist() == [150.0, 200.0, 300.0]
    np.testing.assert_allclose(mean, [5.75, (2 + 10 + 10 / 3) / 2, 11.5])
    np.testing.assert_allclose(std, [4.25, (10 + 10 / 3 - 2) / 2, 8.5])


# ---- pieces ----------------------------------------------------------------------------------------------


def test_parse_params_reads_yaml_scalars_aliases_and_prompt_fields():
    overrides = parse_params(
        ["lr:1e-3", "double_q:false", "tau:null", "prompt_config.sample_width:20", "prompt_config.route_noise:gumbel"]
    )
    assert overrides == {
        "learning_rate": 0.001,
        "double_q": False,
        "tau": None,
        "prompt_config": {"sample_width": 20, "route_noise": "gumbel"},
    }
    assert parse_params(["env_kwargs.world_state:raw", "env_kwargs.episode_limit:50"]) == {
        "env_kwargs": {"world_state": "raw", "episode_limit": 50}
    }
    assert isinstance(parse_params(["batch_size:8"])["batch_size"], int)


def test_the_registry_names_every_algorithm_and_what_it_records():
    assert list(ALGOS) == ["qmix", "iql", "vdn", "drqn"]
    assert [entry.legacy_env_backend for entry in ALGOS.values()] == ["mpe2", "mpe2", "mpe2", None]
    with pytest.raises(ValueError, match="unknown algorithm 'ppo'; valid: qmix, iql, vdn, drqn"):
        resolve_run_config("ppo", "spread-3")
    with pytest.raises(ValueError, match="unknown prompt 'forest'; valid: none, tree, pool"):
        resolve_run_config("qmix", "spread-3", prompt="forest")


def test_constructor_keywords_see_through_qmix_kwargs():
    names = set(_parameter_names("qmix"))
    assert {"learning_rate", "batch_size", "prompt_config", "mixing_embed_dim", "hypernet_hidden_dim"} <= names
    assert "mixing_embed_dim" not in _parameter_names("iql")


def _parameter_names(algo: str) -> list[str]:
    import inspect

    return list(inspect.signature(ALGOS[algo].keywords()).parameters)


@pytest.mark.parametrize("algo", ["qmix", "iql", "vdn"])
def test_shipped_zoo_configs_resolve_for_every_task(algo):
    data = read_yaml(default_conf_path(algo))
    assert set(ZOO_TASKS) <= set(data)
    for task in ZOO_TASKS:
        hyperparameters, n_timesteps = resolve_hyperparameters(data, task, ALGOS[algo].keywords())
        prompt_config = PromptConfig.from_dict(hyperparameters["prompt_config"])
        assert n_timesteps >= 100_000 and prompt_config.switch_threshold == 0.1
        assert (prompt_config.sample_width, prompt_config.prune_width, prompt_config.predictor_train_interval) == (
            15,
            7,
            400,
        )
        tag = task.startswith("tag")
        assert (prompt_config.max_depth, prompt_config.prune_depth) == ((20, 10) if tag else (25, 13))
        assert hyperparameters["learning_rate"] == 5e-4 and hyperparameters["batch_size"] == 32


def test_run_folder_trains_into_exactly_that_folder_once(tmp_path, capsys):
    folder = tmp_path / "runs" / "mine"
    argv = ["train", "--algo", "iql", "--env", "spread-3", "--seed", "0", "-n", "100", "--eval-freq", "0"]
    argv += ["--save-freq", "0", "--verbose", "0", "--run-folder", str(folder), "--params", *TINY]
    assert run(argv) == 0
    assert read_run_config(folder).algo == "iql" and (folder / "model.zip").is_file()
    assert run(argv) == 1
    assert f"{folder} holds a run already; continue it with marl train --resume" in capsys.readouterr().err
    assert run([*argv, "-f", str(tmp_path)]) == 1
    assert "--run-folder names the run's folder itself; drop -f" in capsys.readouterr().err


def test_a_seed_is_drawn_and_recorded_when_not_given():
    config = resolve_run_config("iql", "tag-3")
    assert isinstance(config.seed, int) and 0 <= config.seed < 2**31
    assert config.n_timesteps == 300_000 and config.prompt == "none" and config.eval_freq == 5000


def test_truncate_progress_drops_rows_after_the_checkpoint(tmp_path):
    (tmp_path / "progress.csv").write_text("a,time/total_timesteps\n1,100\n2,\n3,200\n4,300\n")
    truncate_progress(tmp_path, 200)
    assert (tmp_path / "progress.csv").read_text() == "a,time/total_timesteps\n1,100\n2,\n3,200\n"


def test_appending_csv_keeps_the_rows_and_widens_for_new_columns(tmp_path):
    path = tmp_path / "progress.csv"
    path.write_text("a,b\n1,2\n")
    writer = AppendingCSVOutputFormat(path)
    writer.write({"a": 3, "b": 4}, {"a": (), "b": ()})
    writer.write({"a": 5, "c": 6}, {"a": (), "c": ()})
    writer.close()
    with path.open() as file:
        assert list(csv.reader(file)) == [["a", "b", "c"], ["1", "2", ""], ["3", "4", ""], ["5", "", "6"]]


def test_evaluations_up_to():
    evaluations = Evaluations(np.array([100, 200, 300]), np.arange(6.0).reshape(3, 2), np.full((3, 2), 25))
    kept = evaluations.up_to(200)
    assert kept.timesteps.tolist() == [100, 200] and kept.results.tolist() == [[0.0, 1.0], [2.0, 3.0]]


# ---- bad input -------------------------------------------------------------------------------------------


def _config_only_folder(path: Path) -> Path:
    path.mkdir()
    write_run_config(path, RunConfig("qmix", "spread-3", "none", 0, 300, 100, 2, 100, "cpu"))
    return path


def _drqn_model_folder(path: Path) -> Path:
    path.mkdir()
    write_run_config(path, RunConfig("drqn", "spread-1", "none", 0, 300, 100, 2, 100, "cpu"))
    DRQN("spread-1", replay_buffer_kwargs={"max_episode_length": 25}).save(path / "model.zip")
    return path


TRAIN = ["train", "--algo", "qmix", "--env", "spread-3", "-n", "100"]


@pytest.mark.parametrize(
    ("argv", "status", "needle"),
    [
        ([], 2, "required: {train,eval,plot,bench,report,tune}"),
        (["train", "--algo", "dqn", "--env", "spread-3"], 2, "invalid choice: 'dqn'"),
        (["train", "--algo", "qmix", "--env", "spread-x"], 1, "spread-x"),
        (["train", "--algo", "qmix", "--env", "ant-3"], 1, "valid: spread-N"),
        (["train", "--algo", "qmix"], 1, "--env"),
        (["train", "--algo", "drqn", "--env", "spread-3"], 1, "valid: spread-1, tag-1, CartPoleNoVel-v1"),
        (["train", "--algo", "drqn", "--env", "spread-1", "--params", "env_backend:jax"], 1, "'gymnasium', 'vector'"),
        (
            ["train", "--algo", "drqn", "--env", "CartPoleNoVel-v1", "--params", "env_backend:vector"],
            1,
            "spread-1, tag-1",
        ),
        (["train", "--algo", "drqn", "--env", "spread-1", "--params", "n_envs:0"], 1, "n_envs must be an integer >= 1"),
        ([*TRAIN, "--prompt", "forest"], 2, "invalid choice: 'forest'"),
        ([*TRAIN, "-n", "-5"], 2, "must be an integer >= 1"),
        ([*TRAIN, "--params", "foo:1"], 1, "['foo']"),
        ([*TRAIN, "--params", "batch_size:abc"], 1, "batch_size"),
        ([*TRAIN, "--params", "lr:-1"], 1, "learning_rate"),
        ([*TRAIN, "--params", "prompt_config.sample_width:0"], 1, "sample_width"),
        ([*TRAIN, "--params", "prompt_config.bogus:1"], 1, "bogus"),
        ([*TRAIN, "--params", "sample_width20"], 1, "key:value"),
        ([*TRAIN, "--params", "optimizer.lr:1"], 1, "prompt_config.<field> or env_kwargs.<field>"),
        ([*TRAIN, "--params", "env_kwargs.episode_limt:10"], 1, "episode_limt"),
        (["train", "--algo", "drqn", "--env", "spread-1", "--params", "env_kwargs.episode_limt:10"], 1, "episode_limt"),
        (
            ["train", "--algo", "drqn", "--env", "CartPoleNoVel-v1", "--params", "env_kwargs.episode_limit:10"],
            1,
            "do not fit CartPoleNoVel-v1",
        ),
        ([*TRAIN, "--params", "seed:3"], 1, "--seed"),
        (["train", "--algo", "iql", "--env", "spread-3", "--params", "mixing_embed_dim:8"], 1, "mixing_embed_dim"),
        ([*TRAIN, "--conf", "no/such.yml"], 1, "no/such.yml"),
        (["train", "--resume", "{missing}"], 1, "No run folder"),
        (["train", "--resume", "{empty}"], 1, "config.yml"),
        (["train", "--resume", "{config_only}"], 1, "no checkpoint"),
        (["train", "--resume", "{config_only}", "--algo", "iql"], 1, "drop --algo"),
        (["eval", "{missing}"], 1, "No run folder"),
        (["eval", "{empty}"], 1, "config.yml"),
        (["eval", "{config_only}"], 1, "model.zip"),
        (["eval", "{config_only}", "--model", "best"], 1, "best_model.zip"),
        (["eval", "{config_only}", "--render", "out.mp4"], 1, ".gif"),
        (["eval", "{config_only}", "--episodes", "0"], 2, ">= 1"),
        (["eval", "{drqn_run}", "--controller", "collaborative"], 1, "multi-agent algorithms, not drqn"),
        (["eval", "{config_only}", "--policy", "random", "--env", "spread-3"], 1, "drop the run folder"),
        (["eval", "--policy", "heuristic"], 1, "needs --env TASK"),
        (
            ["eval", "--policy", "heuristic", "--env", "rware-tiny-2ag"],
            1,
            "families with one: spread, tag, reference, lbf",
        ),
        (["eval", "--policy", "best", "--env", "spread-3"], 2, "'heuristic', 'random'"),
        (["eval"], 1, "a run folder (the run's task) or --policy {heuristic|random} --env TASK"),
        (["eval", "{config_only}", "--env", "spread-3"], 1, "or --policy {heuristic|random}"),
        (["plot", "{missing}"], 1, "no run folder"),
        (["plot", "{empty}"], 1, "config.yml"),
        (["plot", "{config_only}"], 1, "no evaluations"),
    ],
)
def test_bad_input_exits_non_zero_with_one_line(tmp_path, capsys, argv, status, needle):
    folders = {
        "missing": str(tmp_path / "missing"),
        "empty": str(Path(tmp_path / "empty").resolve()),
        "config_only": str(_config_only_folder(tmp_path / "config_only")),
        "drqn_run": str(_drqn_model_folder(tmp_path / "drqn_run")),
    }
    (tmp_path / "empty").mkdir()
    argv = [arg.format(**folders) for arg in argv]
    if argv[:1] == ["train"]:
        argv += ["-f", str(tmp_path / "logs")] if "--resume" not in argv else []
    assert run(argv) == status
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("marl: error: ") and needle in err
    assert not (tmp_path / "logs").exists()  # a rejected run leaves no folder behind


def test_flush_denormals_flushes_subnormal_floats_in_the_process(tmp_path):
    subnormal = th.tensor([1e-40])
    assert float(subnormal * 2) > 0
    try:
        main(["eval", str(tmp_path / "missing"), "--flush-denormals"])  # the flag acts before the command runs
        assert float(subnormal * 2) == 0.0
    finally:
        th.set_flush_denormal(False)
    assert float(subnormal * 2) > 0


def test_python_m_marl_help():
    result = subprocess.run([sys.executable, "-m", "marl", "--help"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "train" in result.stdout and "plot" in result.stdout
