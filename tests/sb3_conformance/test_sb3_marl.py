"""SB3's save/load, predict and determinism tests on marl's IQL, VDN and QMIX."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import torch as th

from marl import IQL, QMIX, VDN, MultiAgentAlgorithm
from sb3_ctx.envs import make_task

TASK = "spread-3"
FAST = dict(batch_size=4, buffer_size=50, epsilon_anneal_time=500, target_update_interval=5, hidden_dim=16, seed=0)
ALGORITHMS = [IQL, VDN, QMIX]


def first_observations(seed: int = 0) -> np.ndarray:
    """``[n_agents, obs_dim]`` of a fresh episode."""
    return make_task(TASK).reset(seed=seed)[0]


def same_parameters(a: MultiAgentAlgorithm, b: MultiAgentAlgorithm) -> bool:
    return all(th.equal(x, y) for x, y in zip(a.learner.params, b.learner.params, strict=True))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("target", ["path", "file"])
def test_save_load(algorithm, target, tmp_path):
    """Mirrors ``tests/test_save_load.py::test_save_load`` of stable-baselines3 (a path, or an open file)."""
    model = algorithm(TASK, **FAST).learn(100)
    obs = first_observations()
    actions, (hidden, _) = model.predict(obs, deterministic=True)
    if target == "path":
        model.save(tmp_path / "model")  # .zip added, as in SB3
        source: Path | io.BytesIO = tmp_path / "model.zip"
    else:
        source = io.BytesIO()
        model.save(source)
        source.seek(0)
    loaded = algorithm.load(source)
    assert same_parameters(model, loaded) and loaded.num_timesteps == model.num_timesteps
    loaded_actions, (loaded_hidden, _) = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(loaded_actions, actions)
    np.testing.assert_array_equal(loaded_hidden, hidden)
    loaded.learn(50, reset_num_timesteps=False)
    assert loaded.num_timesteps > model.num_timesteps


def test_load_refuses_another_algorithm():
    """Mirrors ``tests/test_save_load.py::test_load_invalid_object`` of stable-baselines3 (a clear error)."""
    saved = io.BytesIO()
    VDN(TASK, **FAST).save(saved)
    saved.seek(0)
    with pytest.raises(ValueError, match="holds a VDN model, not QMIX"):
        QMIX.load(saved)
    with pytest.raises(ValueError, match="not a model saved by marl"):
        QMIX.load(io.BytesIO(b"not a zip"))


def test_save_load_replay_buffer(tmp_path):
    """Mirrors ``tests/test_save_load.py::test_save_load_replay_buffer`` of stable-baselines3."""
    model = QMIX(TASK, **FAST).learn(100)
    saved = {name: np.copy(value) for name, value in model.episode_storage.state_dict().items()}
    model.save_replay_buffer(tmp_path / "replay_buffer.pkl")
    fresh = QMIX(TASK, **FAST)  # an empty buffer, so nothing compared below is the saved model's own arrays
    fresh.load_replay_buffer(tmp_path / "replay_buffer.pkl")
    loaded = fresh.episode_storage.state_dict()
    assert len(fresh.episode_storage) == len(model.episode_storage) > 0
    for name, value in saved.items():
        np.testing.assert_array_equal(loaded[name], value)


def test_predict_explores_unless_deterministic():
    """Mirrors ``tests/test_predict.py::test_dqn_epsilon_greedy`` of stable-baselines3: SB3's default explores."""
    model = VDN(TASK, **FAST)
    assert model.exploration_rate == 1.0
    obs = np.repeat(first_observations()[None], 64, axis=0)
    explored, _ = model.predict(obs)
    greedy, _ = model.predict(obs, deterministic=True)
    assert (explored != greedy).any()
    np.testing.assert_array_equal(greedy, np.repeat(greedy[:1], 64, axis=0))


def test_mixing_reset_tuple_and_observations():
    """Mirrors ``tests/test_predict.py::test_mixing_gym_vecenv_api`` of stable-baselines3."""
    with pytest.raises(ValueError, match="pass obs alone"):
        IQL(TASK, **FAST).predict(make_task(TASK).reset(seed=0))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_deterministic_training_common(algorithm):
    """Mirrors ``tests/test_deterministic.py::test_deterministic_training_common`` of stable-baselines3."""
    first, second = (algorithm(TASK, **FAST).learn(100) for _ in range(2))
    assert same_parameters(first, second)
    obs = first_observations(seed=1)
    np.testing.assert_array_equal(first.predict(obs)[0], second.predict(obs)[0])
