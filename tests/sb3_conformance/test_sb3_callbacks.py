"""SB3's callback tests on DRQN and PromptedDRQN: every stock callback, cancelling, vectorised evaluation."""

from __future__ import annotations

import gymnasium as gym
import pytest
from conformance_models import ENV_ID, EPISODE_LIMIT, MODEL_CLASSES, make_model
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
    EveryNTimesteps,
    LogEveryNTimesteps,
    StopTrainingOnMaxEpisodes,
    StopTrainingOnNoModelImprovement,
    StopTrainingOnRewardThreshold,
)
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecMonitor

from sb3_ctx.drqn import DRQN
from sb3_ctx.envs.vector import SingleAgentVecEnv


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_callbacks(model_class, tmp_path):
    """Mirrors ``tests/test_callbacks.py::test_callbacks`` of stable-baselines3."""
    model = make_model(model_class)
    checkpoint = CheckpointCallback(save_freq=64, save_path=str(tmp_path), save_replay_buffer=True)
    evaluation = EvalCallback(
        gym.make(ENV_ID),
        callback_on_new_best=StopTrainingOnRewardThreshold(reward_threshold=1e9),
        callback_after_eval=StopTrainingOnNoModelImprovement(max_no_improvement_evals=2, min_evals=1),
        best_model_save_path=str(tmp_path),
        log_path=str(tmp_path),
        eval_freq=32,
        n_eval_episodes=1,
        warn=False,
    )
    on_event = CheckpointCallback(save_freq=1, save_path=str(tmp_path), name_prefix="event")
    event = EveryNTimesteps(n_steps=64, callback=on_event)
    callback = CallbackList(
        [checkpoint, evaluation, event, LogEveryNTimesteps(n_steps=32), StopTrainingOnMaxEpisodes(100)]
    )
    model.learn(128, callback=callback)
    # The callbacks see the loop's locals, children included, and count the model's steps.
    assert model.env.observation_space.contains(callback.locals["new_obs"][0])
    assert checkpoint.locals["new_obs"] is callback.locals["new_obs"]
    assert on_event.locals["new_obs"] is callback.locals["new_obs"]
    assert event.num_timesteps == event.n_calls == model.num_timesteps == 128
    saved = {path.name for path in tmp_path.iterdir()}
    assert {"rl_model_64_steps.zip", "rl_model_replay_buffer_128_steps.pkl", "best_model.zip"} <= saved
    assert {"event_64_steps.zip", "event_128_steps.zip", "evaluations.npz"} <= saved
    model.learn(32, callback=None)
    model.learn(32, callback=[checkpoint, evaluation], progress_bar=True)  # a list, wrapped by SB3
    model.learn(32, callback=lambda _locals, _globals: True)  # the old function style


class AlwaysFail(BaseCallback):
    """Stops the run at its first step."""

    def _on_step(self) -> bool:
        return False


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_callbacks_can_cancel_runs(model_class):
    """Mirrors ``tests/test_callbacks.py::test_callbacks_can_cancel_runs`` of stable-baselines3."""
    callback = AlwaysFail()
    model = make_model(model_class).learn(100, callback=callback)
    assert callback.n_calls == 1 and model.num_timesteps == 1


def test_max_episodes_counts_every_env():
    """Mirrors the multi-env part of ``tests/test_callbacks.py::test_callbacks`` of stable-baselines3."""
    n_envs = 2
    stop = StopTrainingOnMaxEpisodes(max_episodes=1)
    model = make_model(DRQN, make_vec_env(ENV_ID, n_envs=n_envs, seed=0)).learn(512, callback=stop)
    # Both envs end their first episode at the same step: one episode each, then it stops.
    assert stop.n_episodes == n_envs
    assert model.num_timesteps == n_envs * EPISODE_LIMIT


def test_eval_callback_vec_env(tmp_path):
    """Mirrors ``tests/test_callbacks.py::test_eval_callback_vec_env`` of stable-baselines3 (on our VecEnv)."""
    n_eval_envs = 3
    eval_env = VecMonitor(SingleAgentVecEnv(ENV_ID, n_eval_envs))
    evaluation = EvalCallback(eval_env, n_eval_episodes=n_eval_envs, eval_freq=50, log_path=str(tmp_path))
    make_model(DRQN, VecMonitor(SingleAgentVecEnv(ENV_ID))).learn(100, callback=evaluation)
    assert evaluation.evaluations_results and len(evaluation.evaluations_results[-1]) == n_eval_envs
    assert evaluation.evaluations_length[-1] == [EPISODE_LIMIT] * n_eval_envs
