"""
SB3's predict and determinism tests, and sb3-contrib's recurrent predict contract (RecurrentPPO's), on DRQN
and PromptedDRQN; train/eval mode as SB3's tests check it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conformance_models import ENV_ID, EPISODE_LIMIT, MODEL_CLASSES, make_model, rollout_observations
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecMonitor

from sb3_ctx.drqn import DRQN
from sb3_ctx.envs.vector import SingleAgentVecEnv

HIDDEN = 16  # conformance_models.FAST's hidden_dim


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_predict(model_class):
    """Mirrors ``tests/test_predict.py::test_predict`` of stable-baselines3 (one observation and a batch)."""
    model = make_model(model_class).learn(50)
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    action, state = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action) and action.shape == () and state.shape == (1, HIDDEN)
    env.step(action)
    vec_env = make_vec_env(ENV_ID, n_envs=2)
    actions, states = model.predict(vec_env.reset(), deterministic=True)
    assert actions.shape == (2,) and states.shape == (2, HIDDEN)
    vec_env.step(actions)


def test_dqn_epsilon_greedy():
    """Mirrors ``tests/test_predict.py::test_dqn_epsilon_greedy`` of stable-baselines3."""
    model = make_model(DRQN)
    model.exploration_rate = 1.0
    obs = np.repeat(gym.make(ENV_ID).reset(seed=0)[0][None], 200, axis=0)
    explored, _ = model.predict(obs, deterministic=False)
    greedy, _ = model.predict(obs, deterministic=True)
    assert model.action_space.contains(int(explored[0]))
    assert len(set(explored.tolist())) > 1 and len(set(greedy.tolist())) == 1


def test_mixing_gym_vecenv_api():
    """Mirrors ``tests/test_predict.py::test_mixing_gym_vecenv_api`` of stable-baselines3."""
    model = make_model(DRQN)
    with pytest.raises(ValueError, match=r"mixes gymnasium's API.*with SB3's VecEnv API"):
        model.predict(gym.make(ENV_ID).reset(seed=0))


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_deterministic_training_common(model_class):
    """Mirrors ``tests/test_deterministic.py::test_deterministic_training_common`` of stable-baselines3."""
    results = []
    for _ in range(2):
        model = make_model(model_class).learn(150)
        observations = rollout_observations(model.get_env(), seed=3)
        actions, states = model.predict(observations, deterministic=False)
        results.append((model.policy.state_dict(), actions, states))
    (params_a, actions_a, states_a), (params_b, actions_b, states_b) = results
    assert all(th.equal(value, params_b[key]) for key, value in params_a.items())
    np.testing.assert_array_equal(actions_a, actions_b)
    np.testing.assert_array_equal(states_a, states_b)


def test_recurrent_state_contract():
    """
    The predict contract of sb3-contrib's ``RecurrentPPO`` (``sb3_contrib/ppo_recurrent/ppo_recurrent.py``
    ``predict``, as ``tests/test_lstm.py::test_run`` exercises it): states in and out, ``episode_start`` resets.
    """
    model = make_model(DRQN).learn(100)
    obs = rollout_observations(model.get_env(), n_steps=2)
    _, fresh = model.predict(obs, deterministic=True)
    _, zeros = model.predict(obs, state=np.zeros((2, HIDDEN), np.float32), deterministic=True)
    np.testing.assert_array_equal(fresh, zeros)  # None is the zero state
    carried = fresh + 1.0
    _, advanced = model.predict(obs, state=carried, episode_start=np.array([False, False]), deterministic=True)
    _, restarted = model.predict(obs, state=carried, episode_start=np.array([True, False]), deterministic=True)
    np.testing.assert_array_equal(restarted[0], fresh[0])  # the state restarts where the episode does
    np.testing.assert_array_equal(restarted[1], advanced[1])
    assert not np.allclose(advanced[0], fresh[0])
    with pytest.raises(ValueError, match="state must have shape"):
        model.predict(obs, state=np.zeros((3, HIDDEN), np.float32))


def test_recurrent_states_are_per_env():
    """sb3-contrib's recurrent contract with n_envs > 1: each env's state depends on its own observations only."""
    model = make_model(DRQN, make_vec_env(ENV_ID, n_envs=2, seed=0)).learn(100)
    obs = model.get_env().reset()
    changed = obs.copy()
    changed[1] += 5.0
    _, states = model.predict(obs, deterministic=True)
    _, changed_states = model.predict(changed, deterministic=True)
    np.testing.assert_array_equal(states[0], changed_states[0])
    assert not np.allclose(states[1], changed_states[1])
    assert model._rollout_state.shape == (2, HIDDEN)


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_evaluate_policy_threads_the_state(model_class):
    """``evaluate_policy`` on n_envs > 1, as sb3-contrib's recurrent tests (``tests/test_lstm.py``) call it."""
    model = make_model(model_class).learn(50)
    returns, lengths = evaluate_policy(
        model, VecMonitor(SingleAgentVecEnv(ENV_ID, 2)), n_eval_episodes=4, return_episode_rewards=True
    )
    assert len(returns) == 4 and lengths == [EPISODE_LIMIT] * 4


def test_train_eval_mode():
    """
    Mirrors ``tests/test_train_eval_mode.py::test_dqn_train_with_batch_norm`` and
    ``::test_predict_with_dropout_batch_norm`` of stable-baselines3: train mode only inside ``train``, the target
    network always in eval mode.
    """
    model = make_model(DRQN)
    assert not model.q_net_target.training
    model.learn(100)
    assert not model.q_net_target.training
    model.policy.set_training_mode(True)
    assert model.q_net.training and model.policy.training and not model.q_net_target.training
    obs = rollout_observations(model.get_env())
    model.predict(obs, deterministic=True)
    assert not model.q_net.training and not model.policy.training  # predict switched to eval mode
