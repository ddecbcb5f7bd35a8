"""SB3's env checker and VecEnv tests on the single-agent tasks and on ``SingleAgentVecEnv``."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from conformance_models import ENV_ID, EPISODE_LIMIT, make_model
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

from sb3_ctx.drqn import CARTPOLE_NO_VEL_ID, DRQN
from sb3_ctx.envs.vector import SingleAgentVecEnv

N_ENVS = 3


@pytest.mark.parametrize("env_id", [ENV_ID, "tag-1", CARTPOLE_NO_VEL_ID])
def test_check_env(env_id):
    """The checker as ``tests/test_env_checker.py`` of stable-baselines3 runs it: no error and no warning."""
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        check_env(gym.make(env_id).unwrapped, warn=True)
    assert not [str(record.message) for record in records]


def test_vecenv_custom_calls():
    """Mirrors ``tests/test_vec_envs.py::test_vecenv_custom_calls`` of stable-baselines3, as far as a batch allows."""
    vec_env = SingleAgentVecEnv(ENV_ID, N_ENVS)
    assert vec_env.get_attr("episode_limit") == [EPISODE_LIMIT] * N_ENVS
    assert vec_env.get_attr("episode_limit", indices=[0, 2]) == [EPISODE_LIMIT] * 2
    assert vec_env.has_attr("episode_limit") and not vec_env.has_attr("no_such_attribute")
    vec_env.set_attr("current_step", 7)  # for every env at once: they share the batch's attributes
    assert vec_env.get_attr("current_step") == [7] * N_ENVS
    with pytest.raises(ValueError, match="indices=None"):
        vec_env.set_attr("current_step", 0, indices=[1])
    with pytest.raises(AttributeError, match="read-only"):
        vec_env.set_attr("episode_limit", 3)
    assert vec_env.env_method("get_wrapper_attr", "episode_limit", indices=[1]) == [EPISODE_LIMIT]
    with pytest.raises(AttributeError, match=r"supported: \['get_wrapper_attr', 'render'\]"):
        vec_env.env_method("seed", 0)
    with pytest.raises(NotImplementedError, match="mpe2"):
        vec_env.env_method("render")  # the vector backend does not render, and says which does
    assert vec_env.env_is_wrapped(Monitor) == [False] * N_ENVS  # tests/test_vec_envs.py::test_vec_env_is_wrapped


@pytest.mark.parametrize("wrapper", [None, VecMonitor, VecNormalize, VecFrameStack])
def test_vecenv_terminal_obs(wrapper):
    """Mirrors ``tests/test_vec_envs.py::test_vecenv_terminal_obs`` of stable-baselines3 (fixed-length episodes)."""
    vec_env = SingleAgentVecEnv(ENV_ID, N_ENVS)
    if wrapper is VecFrameStack:
        vec_env = VecFrameStack(vec_env, n_stack=2)
    elif wrapper is not None:
        vec_env = wrapper(vec_env)
    vec_env.reset()
    actions = np.zeros(N_ENVS, dtype=np.int64)
    for step in range(1, EPISODE_LIMIT + 1):
        obs, rewards, dones, infos = vec_env.step(actions)
        assert obs.shape == (N_ENVS, *vec_env.observation_space.shape) and rewards.shape == dones.shape == (N_ENVS,)
        assert list(dones) == [step == EPISODE_LIMIT] * N_ENVS
        for info in infos:
            assert ("terminal_observation" in info) == (step == EPISODE_LIMIT)
    for info in infos:
        assert info["terminal_observation"].shape == vec_env.observation_space.shape
        assert info["TimeLimit.truncated"]
    vec_env.close()


def test_vec_seeding():
    """Mirrors ``tests/test_vec_envs.py::test_vec_seeding`` and ``::test_vec_deterministic`` of stable-baselines3."""

    def first_observations(seed: int) -> np.ndarray:
        vec_env = SingleAgentVecEnv(ENV_ID, N_ENVS)
        vec_env.seed(seed)
        return vec_env.reset()

    obs = first_observations(3)
    np.testing.assert_array_equal(obs, first_observations(3))
    assert not np.allclose(obs, first_observations(4))
    assert not np.allclose(obs[0], obs[1])  # env b is seeded with seed + b
    # As DummyVecEnv over gym.make: env b plays the episodes of a gymnasium env reset with seed + b.
    np.testing.assert_allclose(obs[1], gym.make(ENV_ID).reset(seed=4)[0], rtol=1e-6)


def test_offpolicy_normalization():
    """Mirrors ``tests/test_vec_normalize.py::test_offpolicy_normalization`` of stable-baselines3."""
    env = VecNormalize(SingleAgentVecEnv(ENV_ID, 2), norm_obs=True, norm_reward=True, clip_obs=10.0)
    model = make_model(DRQN, env).learn(100)
    assert model.get_vec_normalize_env() is env and env.obs_rms.count > 1
    assert model.replay_buffer.n_episodes > 0


def test_framestack_vecenv():
    """Mirrors ``tests/test_vec_envs.py::test_framestack_vecenv`` of stable-baselines3, with DRQN learning on it."""
    env = VecFrameStack(VecMonitor(SingleAgentVecEnv(ENV_ID, 2)), n_stack=2)
    assert env.observation_space.shape == (2 * SingleAgentVecEnv(ENV_ID).observation_space.shape[0],)
    model = make_model(DRQN, env).learn(96)
    assert model.num_timesteps == 96 and model.replay_buffer.n_episodes > 0
