"""
IQL/VDN/QMIX on either env backend (``env_backend``): the mechanics of training, prompting, saving and fidelity;
and DRQN/PromptedDRQN on :class:`~sb3_ctx.envs.vector.SingleAgentVecEnv`, SB3's ``VecEnv`` over ``make_vec_task``.
"""

from __future__ import annotations

import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from marl import IQL, QMIX, VDN, evaluate
from marl.callbacks import make_eval_runner
from marl.cli import main as marl_main
from marl.controller import MultiAgentController
from marl.registry import record_episode
from marl.run_folder import RunConfig, read_run_config, write_run_config
from marl.runner import ParallelRunner
from sb3_ctx.drqn import DRQN, PromptedDRQN
from sb3_ctx.envs import make_vec_task
from sb3_ctx.envs.vector import Mpe2VecTask, SingleAgentVecEnv, VectorMPETask

TASK = "spread-3"
# Small enough that gradient steps happen within a few hundred env steps.
FAST = dict(batch_size=4, buffer_size=50, epsilon_anneal_time=500, target_update_interval=5, hidden_dim=8)
PROMPT_FAST = dict(
    warmup_episodes=2,
    predictor_train_interval=50,
    build_trajectories=8,
    cluster_trajectories=8,
    n_routes=4,
    predictor_epochs=1,
    predictor_hidden_dim=8,
)


class ControlCounter(BaseCallback):
    """Counts the env steps (over all envs) that the prompter will choose, step after step."""

    def __init__(self) -> None:
        super().__init__()
        self.prompted = 0

    def _on_step(self) -> bool:
        self.prompted += int(self.model.prompter.in_control().sum())
        return True


@pytest.mark.parametrize("algo", [IQL, VDN, QMIX])
def test_a_learner_trains_on_the_vector_backend(algo):
    model = algo(TASK, seed=0, n_envs=4, **FAST)
    assert model.env_backend == "vector"  # the default
    assert isinstance(model.runner.envs, VectorMPETask) and model.runner.num_envs == 4
    model.learn(300)  # 75 steps of 4 envs: every env finishes 3 whole episodes of 25 steps
    storage = model.episode_storage
    assert model.num_timesteps == 300 and storage.n_added == 12 and model.learner.n_updates > 0
    assert storage.obs.shape[1:] == (26, 3, 18) and storage.state.shape[1:] == (26, 54)
    assert np.all(storage.lengths[:12] == 25) and not storage.terminated[:12].any()  # spread ends by its time limit
    assert np.all(storage.rewards[:12] < 0) and np.all((storage.actions[:12] >= 0) & (storage.actions[:12] < 5))


def test_the_runner_records_short_episodes_with_their_terminal_observations():
    envs = make_vec_task(TASK, 3, episode_limit=7)
    controller = MultiAgentController(envs.n_agents, envs.obs_dim, envs.n_actions, hidden_dim=8)
    runner = ParallelRunner(envs, controller)
    runner.reset(seed=5)
    rng = np.random.default_rng(0)
    results = [runner.step(0.5, rng) for _ in range(7)]
    assert not any(result.dones.any() for result in results[:6]) and results[6].dones.all()
    episodes = results[6].finished
    assert [(episode.length, episode.terminated) for episode in episodes] == [(7, False)] * 3
    for env, episode in enumerate(episodes):
        info = results[6].infos[env]
        np.testing.assert_array_equal(episode.obs[-1], info["terminal_observation"])
        np.testing.assert_array_equal(episode.state[-1], info["terminal_state"])
        assert info["TimeLimit.truncated"]
        np.testing.assert_array_equal(episode.rewards, np.float32([r.rewards[env] for r in results]))
    # The envs reset themselves: the runner acts on the new episodes' first observations.
    np.testing.assert_array_equal(runner.obs, runner._recorder.obs[:, 0])
    assert (runner.last_actions == -1).all() and (runner._recorder.steps == 0).all()


@pytest.mark.parametrize("style", ["prefix", "explore", "greedy"])
def test_prompting_drives_training_steps_on_the_vector_backend(style):
    config = {**PROMPT_FAST, "prompt_style": style}
    model = QMIX(TASK, seed=0, n_envs=2, prompt="tree", prompt_config=config, **FAST)
    counter = ControlCounter()
    model.learn(400, callback=counter)
    assert isinstance(model.runner.envs, VectorMPETask)
    assert model.prompter.predictor_trained and counter.prompted > 0
    assert model.runner.prompter is model.prompter and model.prompter.prompt_style == style


@pytest.mark.parametrize("backend", ["vector", "mpe2"])
def test_save_and_load_keep_the_env_backend(tmp_path, backend):
    model = IQL(TASK, seed=0, n_envs=2, env_backend=backend, **FAST)
    model.learn(100)
    model.save(tmp_path / "model")
    loaded = IQL.load(tmp_path / "model.zip")
    assert loaded.env_backend == backend and loaded.runner.envs.backend == backend
    with zipfile.ZipFile(tmp_path / "model.zip") as archive:
        assert json.loads(archive.read("data.json"))["hyperparameters"]["env_backend"] == backend
    # Evaluation envs follow the model's backend.
    assert make_eval_runner(loaded, n_envs=2).envs.backend == backend


def test_a_model_saved_before_env_backend_existed_loads_on_mpe2(tmp_path):
    QMIX(TASK, seed=0, **FAST).save(tmp_path / "new.zip")
    with zipfile.ZipFile(tmp_path / "new.zip") as archive:
        data, state = json.loads(archive.read("data.json")), archive.read("state.pt")
    del data["hyperparameters"]["env_backend"]
    with zipfile.ZipFile(tmp_path / "old.zip", "w") as archive:
        archive.writestr("data.json", json.dumps(data))
        archive.writestr("state.pt", state)
    loaded = QMIX.load(tmp_path / "old.zip")
    assert loaded.env_backend == "mpe2" and isinstance(loaded.runner.envs, Mpe2VecTask)


@pytest.mark.parametrize("task", ["spread-3", "tag-3", "reference-2"])
def test_both_backends_play_the_same_greedy_episodes(task):
    """Same seed, same networks, greedy: the first episodes of the two backends match step for step."""
    models = {backend: QMIX(task, seed=3, n_envs=2, env_backend=backend, **FAST) for backend in ("mpe2", "vector")}
    played = {
        backend: model.runner.collect_episodes(2, epsilon=0.0, rng=np.random.default_rng(0), seed=11)
        for backend, model in models.items()
    }
    for mpe2, vector in zip(played["mpe2"], played["vector"]):
        np.testing.assert_array_equal(vector.actions, mpe2.actions)
        np.testing.assert_array_equal(vector.obs, mpe2.obs)
        np.testing.assert_array_equal(vector.state, mpe2.state)
        np.testing.assert_allclose(vector.rewards, mpe2.rewards, rtol=0, atol=1e-6)  # float rounding of mpe2's
        assert vector.terminated == mpe2.terminated
    returns = {backend: evaluate(model, n_episodes=3, seed=100)[0] for backend, model in models.items()}
    np.testing.assert_allclose(returns["vector"], returns["mpe2"], rtol=0, atol=1e-4)


def test_the_gif_of_a_vector_model_is_rendered_through_mpe2():
    model = QMIX(TASK, seed=0, **FAST)
    frames = record_episode(model, TASK, seed=1)
    assert len(frames) == 26 and frames[0].dtype == np.uint8 and frames[0].ndim == 3


@pytest.mark.parametrize("bad", ["numpy", "MPE2", None])
def test_a_bad_env_backend_names_the_valid_ones(bad):
    with pytest.raises(ValueError, match=r"env_backend must be one of \['vector', 'mpe2'\]"):
        VDN(TASK, env_backend=bad)


def test_the_command_line_takes_and_records_env_backend(tmp_path, capsys):
    argv = ["train", "--algo", "iql", "--env", TASK, "--seed", "0", "-n", "50", "--eval-freq", "0"]
    argv += ["--save-freq", "0", "-f", str(tmp_path), "--verbose", "0", "--params", "batch_size:4", "hidden_dim:8"]
    assert marl_main(argv) == 0
    assert marl_main([*argv, "env_backend:mpe2"]) == 0
    first, second = (read_run_config(tmp_path / "iql" / f"{TASK}_{k}") for k in (1, 2))
    assert first.hyperparameters["env_backend"] == "vector"  # the zoo config's, recorded
    assert second.hyperparameters["env_backend"] == "mpe2" and second.params["env_backend"] == "mpe2"
    assert marl_main([*argv, "env_backend:numpy"]) == 1
    assert "env_backend must be one of ['vector', 'mpe2'], got 'numpy'" in capsys.readouterr().err


def test_a_run_config_written_before_env_backend_existed_reads_as_mpe2(tmp_path):
    settings = dict(n_timesteps=10, eval_freq=0, eval_episodes=1, save_freq=0, device="cpu", seed=0, prompt="none")
    write_run_config(tmp_path, RunConfig("qmix", TASK, hyperparameters={"batch_size": 4}, **settings))
    assert read_run_config(tmp_path).hyperparameters == {"batch_size": 4, "env_backend": "mpe2"}
    write_run_config(tmp_path, RunConfig("qmix", TASK, hyperparameters={"env_backend": "vector"}, **settings))
    assert read_run_config(tmp_path).hyperparameters == {"env_backend": "vector"}
    write_run_config(tmp_path, RunConfig("drqn", "spread-1", hyperparameters={"batch_size": 4}, **settings))
    assert read_run_config(tmp_path).hyperparameters == {"batch_size": 4}  # none named: gymnasium envs


# ---- DRQN and PromptedDRQN on a single-agent VecEnv over make_vec_task -----------------------------------

DRQN_FAST = dict(learning_starts=50, buffer_size=2500, batch_size=4, sequence_length=8, train_freq=4, seed=0)


@pytest.mark.parametrize("n_envs", [1, 3])
def test_drqn_trains_on_the_vector_vec_env_exactly_as_on_gymnasium_envs(n_envs):
    models = []
    for env in (
        DummyVecEnv([lambda: Monitor(gym.make("spread-1"))] * n_envs),
        VecMonitor(SingleAgentVecEnv("spread-1", n_envs)),
    ):
        # One after the other: DRQN explores with numpy's global generator, which the constructor seeds.
        models.append(DRQN(env, policy_kwargs=dict(hidden_dim=8), **DRQN_FAST).learn(150 * n_envs))
    gym_storage, vec_storage = (model.episode_storage for model in models)
    assert vec_storage.n_added == gym_storage.n_added == 6 * n_envs
    np.testing.assert_array_equal(vec_storage.obs, gym_storage.obs)
    np.testing.assert_array_equal(vec_storage.actions, gym_storage.actions)
    np.testing.assert_allclose(vec_storage.rewards, gym_storage.rewards, rtol=0, atol=1e-6)
    assert models[1]._n_updates == models[0]._n_updates > 0
    assert [info["l"] for info in models[1].ep_info_buffer] == [25] * (6 * n_envs)  # VecMonitor's statistics


def test_prompted_drqn_prompts_on_the_vector_vec_env():
    config = {**PROMPT_FAST, "predictor_train_interval": 40}
    model = PromptedDRQN(VecMonitor(SingleAgentVecEnv("spread-1", 2)), prompt="tree", prompt_config=config, **DRQN_FAST)
    model.learn(300)
    assert model.prompter.predictor_trained and model.episode_storage.n_added == 12


def test_the_single_agent_vec_env_checks_its_task_and_seeds():
    with pytest.raises(ValueError, match="spread-3 has 3 agents"):
        SingleAgentVecEnv("spread-3")
    env = SingleAgentVecEnv("tag-1", 2, backend="mpe2")
    env.seed(4)
    first = env.reset()
    assert first.shape == (2, env.observation_space.shape[0]) and first.dtype == np.float32
    env.seed(4)
    np.testing.assert_array_equal(env.reset(), first)
    assert env.get_images()[0].dtype == np.uint8  # the mpe2 backend renders
    env._seeds = [4, 9]
    with pytest.raises(ValueError, match="seeds env b with s \\+ b"):
        env.reset()


def test_gradient_steps_multiply_the_updates_of_each_training_round():
    one = QMIX("spread-3", seed=0, n_envs=4, batch_size=4, hidden_dim=8)
    four = QMIX("spread-3", seed=0, n_envs=4, batch_size=4, hidden_dim=8, gradient_steps=4)
    one.learn(400)
    four.learn(400)
    assert one.learner.n_updates > 0 and four.learner.n_updates == 4 * one.learner.n_updates
    with pytest.raises(ValueError, match="gradient_steps"):
        QMIX("spread-3", gradient_steps=0)
