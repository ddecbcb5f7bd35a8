"""The SB3-like API of IQL, VDN and QMIX: learn, predict, save/load, the logger and SB3's own callbacks."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    StopTrainingOnMaxEpisodes,
    StopTrainingOnRewardThreshold,
)
from stable_baselines3.common.logger import configure

from marl import IQL, QMIX, VDN, MultiAgentAlgorithm, MultiAgentEvalCallback, evaluate
from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.envs import make_task

TASK = "spread-3"
ALGOS = [IQL, VDN, QMIX]
# Small enough that gradient steps happen within a few hundred env steps.
FAST = dict(batch_size=4, buffer_size=50, epsilon_anneal_time=500, target_update_interval=5, hidden_dim=16)


def play_episode(model: MultiAgentAlgorithm, seed: int) -> list[np.ndarray]:
    """Greedy actions of ``model`` over one episode, acting through ``predict`` with a carried state."""
    env = make_task(TASK)
    obs, _, _ = env.reset(seed=seed)
    state, actions, done = None, [], False
    while not done:
        action, state = model.predict(obs, state=state, deterministic=True)
        actions.append(action)
        obs, _, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    return actions


class Recorder(BaseCallback):
    """Counts every hook; stops training after ``stop_after`` calls when given."""

    def __init__(self, stop_after: int | None = None) -> None:
        super().__init__()
        self.stop_after = stop_after
        self.events: dict[str, int] = {"start": 0, "end": 0, "rollout_start": 0, "rollout_end": 0}
        self.timesteps: list[int] = []

    def _on_training_start(self) -> None:
        self.events["start"] += 1
        assert "total_timesteps" in self.locals

    def _on_rollout_start(self) -> None:
        self.events["rollout_start"] += 1

    def _on_rollout_end(self) -> None:
        self.events["rollout_end"] += 1

    def _on_training_end(self) -> None:
        self.events["end"] += 1

    def _on_step(self) -> bool:
        assert self.locals["dones"].shape == (self.training_env.num_envs,)
        self.timesteps.append(self.num_timesteps)
        return self.stop_after is None or self.n_calls < self.stop_after


# ---- learning ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("algo", ALGOS)
def test_learn_counts_env_steps_and_trains(algo):
    model = algo(TASK, seed=0, n_envs=2, **FAST)
    assert model.learn(300) is model
    assert model.num_timesteps == 300
    # 2 envs x 25 steps finish 2 episodes per batch; one gradient step per batch once 4 episodes are stored.
    assert model._episode_num == 12
    assert model.learner.n_updates == 5
    assert model.exploration_rate == pytest.approx(1.0 - 0.95 * 298 / 500)


def test_learn_continues_or_resets_the_step_count():
    model = QMIX(TASK, seed=0, **FAST)
    model.learn(100)
    episodes = model.episode_storage.n_added
    model.learn(100, reset_num_timesteps=False)
    assert model.num_timesteps == 200
    assert model.episode_storage.n_added == 2 * episodes
    model.learn(50)
    assert model.num_timesteps == 50


def test_the_replay_stores_the_state_once_and_trains_as_with_stored_states():
    # The suite's state is the agents' observations joined: the replay keeps only the observations.
    joined = QMIX(TASK, seed=3, **FAST)
    assert joined.episode_storage.state_from_obs
    stored = QMIX(TASK, seed=3, **FAST)
    storage = joined.episode_storage
    stored.episode_storage = EpisodeStorage(
        storage.capacity, storage.max_length, storage.n_agents, storage.obs_dim, storage.state_dim
    )
    joined.learn(300), stored.learn(300)
    assert joined.learner.n_updates == stored.learner.n_updates > 0
    for a, b in zip(joined.learner.params, stored.learner.params):
        assert th.equal(a, b)
    np.testing.assert_array_equal(joined.episode_storage.state, stored.episode_storage.state)


# ---- predict -----------------------------------------------------------------------------------------


def test_predict_shapes_state_and_episode_start():
    model = QMIX(TASK, seed=0, hidden_dim=16)
    obs = make_task(TASK).reset(seed=0)[0]
    action, (hidden, last) = model.predict(obs, deterministic=True)
    assert action.shape == (3,) and hidden.shape == (3, 16) and np.array_equal(last, action)
    batch = np.stack([obs, obs])
    actions, (hidden2, _) = model.predict(batch, episode_start=np.array([True, True]), deterministic=True)
    assert actions.shape == (2, 3) and hidden2.shape == (2, 3, 16)
    np.testing.assert_array_equal(actions[0], action)
    # episode_start clears a carried state: same action as from scratch.
    restarted, _ = model.predict(obs, state=(hidden + 5.0, last), episode_start=True, deterministic=True)
    np.testing.assert_array_equal(restarted, action)
    with pytest.raises(ValueError, match="observation must have shape"):
        model.predict(np.zeros((3, 17)))


def test_predict_is_decentralised():
    model = QMIX(TASK, seed=0, hidden_dim=16)
    obs = make_task(TASK).reset(seed=0)[0]
    changed = obs.copy()
    changed[1:] += 10.0
    _, (hidden, _) = model.predict(obs)
    _, (hidden_changed, _) = model.predict(changed)
    # Agent 0's recurrent state depends on its own observation only.
    np.testing.assert_allclose(hidden[0], hidden_changed[0], atol=1e-6)
    assert not np.allclose(hidden[1], hidden_changed[1])


# ---- persistence -------------------------------------------------------------------------------------


@pytest.mark.parametrize("algo", ALGOS)
def test_save_load_gives_identical_actions(algo, tmp_path):
    model = algo(TASK, seed=1, **FAST).learn(150)
    model.save(tmp_path / "model")
    assert (tmp_path / "model.zip").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["model.zip"]
    with zipfile.ZipFile(tmp_path / "model.zip") as archive:
        data = json.loads(archive.read("data.json"))
    assert data["algorithm"] == algo.__name__ and data["hyperparameters"]["batch_size"] == 4
    loaded = algo.load(tmp_path / "model.zip")
    assert loaded.num_timesteps == 150 and loaded.learner.n_updates == model.learner.n_updates
    for seed in (0, 1):
        assert np.array_equal(np.stack(play_episode(model, seed)), np.stack(play_episode(loaded, seed)))
    # The base class loads whatever algorithm the file holds.
    assert type(MultiAgentAlgorithm.load(tmp_path / "model")) is algo


def test_env_kwargs_reach_every_env_the_model_makes_and_survive_save_load(tmp_path):
    model = QMIX(TASK, seed=0, env_kwargs={"episode_limit": 10}, **FAST).learn(60)
    assert model.episode_limit == 10 and model.episode_storage.max_length == 10
    assert model.ep_info_buffer and all(length == 10 for _, length in model.ep_info_buffer)
    _, lengths = evaluate(model, n_episodes=2)
    assert lengths.tolist() == [10, 10]  # the eval envs get the overrides as well
    model.save(tmp_path / "model.zip")
    loaded = QMIX.load(tmp_path / "model.zip")
    assert loaded.env_kwargs == {"episode_limit": 10} and evaluate(loaded, n_episodes=2)[1].tolist() == [10, 10]
    # Without overrides the saved hyperparameters are what they were before the option existed.
    QMIX(TASK, **FAST).save(tmp_path / "plain.zip")
    with zipfile.ZipFile(tmp_path / "plain.zip") as archive:
        assert json.loads(archive.read("data.json"))["hyperparameters"]["env_kwargs"] is None


def test_load_errors_name_the_problem(tmp_path):
    VDN(TASK, seed=0, hidden_dim=8).save(tmp_path / "vdn.zip")
    with pytest.raises(ValueError, match="holds a VDN model, not QMIX"):
        QMIX.load(tmp_path / "vdn.zip")
    missing = tmp_path / "nothing.zip"
    with pytest.raises(FileNotFoundError, match="nothing.zip"):
        QMIX.load(missing)
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="corrupt.zip"):
        QMIX.load(corrupt)
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as archive:
        archive.writestr("data.json", "{}")
        weights = io.BytesIO()
        th.save({}, weights)
        archive.writestr("state.pt", weights.getvalue())
    with pytest.raises(ValueError, match="other.zip is not a model saved by marl: .* no algorithm, hyperparameters"):
        QMIX.load(other)


def test_replay_buffer_round_trip_and_resume(tmp_path):
    model = IQL(TASK, seed=0, **FAST).learn(150)
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    resumed = IQL.load(tmp_path / "model.zip")
    resumed.load_replay_buffer(tmp_path / "buffer.pkl")
    assert resumed.episode_storage.n_added == model.episode_storage.n_added == 6
    np.testing.assert_array_equal(resumed.episode_storage.obs, model.episode_storage.obs)
    np.testing.assert_array_equal(resumed.episode_storage.rewards, model.episode_storage.rewards)
    resumed.learn(100, reset_num_timesteps=False)
    assert resumed.num_timesteps == 250 and resumed.episode_storage.n_added == 10
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="bad.npz"):
        resumed.load_replay_buffer(tmp_path / "bad.npz")


def _peak_resident_kib(reset: bool = False) -> int:
    """:return: This process's peak resident memory (VmHWM), after resetting it to the current one if asked."""
    if reset:
        Path("/proc/self/clear_refs").write_text("5")
    status = Path("/proc/self/status").read_text().splitlines()
    return int(next(line for line in status if line.startswith("VmHWM")).split()[1])


@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="needs Linux's resettable peak memory")
def test_loading_a_full_replay_holds_it_once_in_memory(tmp_path):
    model = IQL(TASK, seed=0, **{**FAST, "buffer_size": 8000})
    episode = model.episode_storage
    full = EpisodeStorage(8000, episode.max_length, episode.n_agents, episode.obs_dim, episode.state_dim, True)
    full.obs[:] = np.random.default_rng(0).standard_normal(full.obs.shape)
    full.n_added = 8000
    model.episode_storage = full
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    size_kib = sum(array.nbytes for array in (full.obs, full.actions, full.rewards, full.lengths)) // 1024
    before = _peak_resident_kib(reset=True)
    model.load_replay_buffer(tmp_path / "buffer.pkl")
    grown = _peak_resident_kib() - before
    np.testing.assert_array_equal(model.episode_storage.obs, full.obs)
    assert grown < 1.5 * size_kib  # copying the loaded arrays into the storage made it twice the size


# ---- SB3 callbacks and logger ------------------------------------------------------------------------


def test_sb3_callbacks_run_unchanged(tmp_path):
    model = QMIX(TASK, seed=0, n_envs=2, **FAST)
    recorder = Recorder()
    checkpoint = CheckpointCallback(save_freq=50, save_path=str(tmp_path), name_prefix="ckpt", save_replay_buffer=True)
    model.learn(200, callback=CallbackList([recorder, checkpoint]), progress_bar=True)
    assert recorder.events == {"start": 1, "end": 1, "rollout_start": 4, "rollout_end": 4}
    assert recorder.n_calls == 100
    assert recorder.timesteps == list(range(2, 201, 2))
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "ckpt_100_steps.zip",
        "ckpt_200_steps.zip",
        "ckpt_replay_buffer_100_steps.pkl",
        "ckpt_replay_buffer_200_steps.pkl",
    ]
    assert QMIX.load(tmp_path / "ckpt_200_steps.zip").num_timesteps == 200


def test_a_callback_returning_false_stops_training():
    model = VDN(TASK, seed=0, n_envs=3, **FAST)
    recorder = Recorder(stop_after=10)
    model.learn(1000, callback=[recorder])
    assert model.num_timesteps == 30
    assert recorder.events["end"] == 1


def test_stop_on_max_episodes_reads_dones_and_num_envs():
    model = IQL(TASK, seed=0, n_envs=2, **FAST)
    model.learn(10_000, callback=StopTrainingOnMaxEpisodes(max_episodes=3))
    assert model._episode_num == 6 and model.num_timesteps == 150


def test_logger_writes_the_documented_keys(tmp_path):
    model = QMIX(TASK, seed=0, **FAST)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(150, log_interval=2)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in (
        "rollout/ep_rew_mean",
        "rollout/ep_len_mean",
        "rollout/exploration_rate",
        "train/loss",
        "train/td_error_abs",
        "train/q_taken_agent_mean",
        "train/grad_norm",
        "time/fps",
        "time/episodes",
    ):
        assert key in header


def test_tensorboard_log_folder(tmp_path):
    IQL(TASK, seed=0, tensorboard_log=str(tmp_path), **FAST).learn(100, log_interval=2)
    assert any(path.name.startswith("events.out.tfevents") for path in (tmp_path / "IQL_1").iterdir())


# ---- evaluation --------------------------------------------------------------------------------------


def test_eval_callback_writes_sb3_evaluations_npz(tmp_path):
    model = QMIX(TASK, seed=0, n_envs=2, **FAST)
    stop = StopTrainingOnRewardThreshold(reward_threshold=1e9)
    callback = MultiAgentEvalCallback(
        n_eval_episodes=5,
        eval_freq=25,
        log_path=str(tmp_path),
        best_model_save_path=str(tmp_path / "best"),
        callback_on_new_best=stop,
        verbose=0,
    )
    model.learn(200, callback=callback)
    with np.load(tmp_path / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [50, 100, 150, 200]
        assert data["results"].shape == (4, 5) and data["ep_lengths"].shape == (4, 5)
        assert (data["ep_lengths"] == 25).all()
        assert callback.best_mean_reward == pytest.approx(data["results"].mean(axis=1).max())
    assert (tmp_path / "best" / "best_model.zip").is_file()
    assert callback.seed == 100_000


def test_evaluate_is_greedy_and_reproducible():
    model = VDN(TASK, seed=0, hidden_dim=16)
    returns, lengths = evaluate(model, n_episodes=6, seed=5)
    again, _ = evaluate(model, n_episodes=6, seed=5)
    assert returns.shape == (6,) and (lengths == 25).all()
    np.testing.assert_array_equal(returns, again)
    # Greedy evaluation through the runner agrees with acting through predict.
    env = make_task(TASK)
    obs, _, _ = env.reset(seed=5)
    state, total, done = None, 0.0, False
    while not done:
        action, state = model.predict(obs, state=state, deterministic=True)
        obs, _, reward, terminated, truncated, _ = env.step(action)
        total, done = total + reward, terminated or truncated
    assert total == pytest.approx(returns[0], rel=1e-5)


# ---- bad inputs --------------------------------------------------------------------------------------


def test_unknown_task_propagates_make_task_error():
    with pytest.raises(ValueError, match="no-such-task"):
        QMIX("no-such-task")


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"learning_rate": -1.0}, "learning_rate"),
        ({"batch_size": 0}, "batch_size"),
        ({"buffer_size": 2.5}, "buffer_size"),
        ({"seed": np.int64(0)}, "seed"),  # seeding and the saved JSON take Python integers only
        ({"gamma": 1.5}, "gamma"),
        ({"epsilon_finish": -0.1}, "epsilon_finish"),
        ({"tau": 0.0}, "tau"),
        ({"n_envs": 0}, "n_envs"),
        ({"train_every_episodes": 0}, "train_every_episodes"),
        ({"double_q": "yes"}, "double_q"),
        ({"mixing_embed_dim": 0}, "mixing_embed_dim"),
        ({"prompt": "forest"}, "prompt"),
        ({"prompt_config": {"n_routes": 4}}, "prompt_config"),
        ({"env_kwargs": {"episode_limt": 10}}, "episode_limt"),
        ({"env_kwargs": [("episode_limit", 10)]}, "env_kwargs"),
    ],
)
def test_bad_hyperparameters_name_themselves(kwargs, name):
    with pytest.raises(ValueError, match=name):
        QMIX(TASK, **kwargs)


def test_constructor_arguments_in_base_order():
    model = QMIX(TASK, 5, 2, hidden_dim=8, mixing_embed_dim=16)
    assert (model.seed, model.n_envs, model.learner.mixer.embed_dim) == (5, 2, 16)


def test_prompt_builds_a_prompter_that_the_runner_consults(tmp_path):
    model = QMIX(TASK, seed=0, prompt="pool", prompt_config={"warmup_episodes": 2}, hidden_dim=8)
    assert model.prompter is not None and model.prompter.mode == "pool"
    assert model.runner.prompter is model.prompter and model.episode_storage is model.replay_buffer
    model.save(tmp_path / "prompted.zip")
    loaded = QMIX.load(tmp_path / "prompted.zip")
    assert loaded.prompt == "pool" and loaded.prompt_config == model.prompt_config


def predictor_episode_return(model: MultiAgentAlgorithm, seed: int) -> float:
    """Team return of one episode where the model's predictor chooses every joint action."""
    env = make_task(TASK)
    obs, _, _ = env.reset(seed=seed)
    hidden = model.prompter.predictor.initial_hidden(1)
    total, done = 0.0, False
    while not done:
        actions, _, hidden = model.prompter.predictor.act(obs[None], hidden)
        obs, _, reward, terminated, truncated, _ = env.step(actions[0])
        total, done = total + reward, terminated or truncated
    return total


def test_collaborative_evaluation_lets_the_predictor_act_and_survives_save_load(tmp_path):
    # Threshold 2 (the largest cosine distance) never fires: the predictor drives whole episodes.
    config = {"warmup_episodes": 2, "predictor_train_interval": 25, "n_routes": 4, "switch_threshold": 2.0}
    model = QMIX(TASK, seed=0, prompt="tree", prompt_config=config, **FAST)
    with pytest.raises(ValueError, match="has not trained its predictor"):
        evaluate(model, n_episodes=2, controller="collaborative")
    model.learn(150)
    collaborative, _ = evaluate(model, n_episodes=3, seed=7, controller="collaborative")
    utility, _ = evaluate(model, n_episodes=3, seed=7)
    assert collaborative[0] == pytest.approx(predictor_episode_return(model, seed=7), rel=1e-5)
    assert not np.allclose(collaborative, utility)
    model.save(tmp_path / "prompted.zip")
    again, _ = evaluate(QMIX.load(tmp_path / "prompted.zip"), n_episodes=3, seed=7, controller="collaborative")
    np.testing.assert_array_equal(again, collaborative)


def test_collaborative_evaluation_errors_name_the_problem():
    plain = QMIX(TASK, seed=0, hidden_dim=8)
    with pytest.raises(ValueError, match="trained without prompting"):
        evaluate(plain, n_episodes=2, controller="collaborative")
    with pytest.raises(ValueError, match=r"valid controllers are \['utility', 'collaborative'\]"):
        evaluate(plain, n_episodes=2, controller="predictor")
