"""
SB3's save/load tests on DRQN and PromptedDRQN: parameters, exclude/include, the replay buffer, the policy
alone, a new env, a fresh process.
"""

from __future__ import annotations

import copy
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conformance_models import ENV_ID, MODEL_CLASSES, greedy_actions, make_model, rollout_observations
from stable_baselines3.common.env_util import make_vec_env

from sb3_ctx.drqn import DRQN, GruQPolicy

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_set_parameters_checks_and_round_trip(model_class):
    """Mirrors ``tests/test_save_load.py::test_save_load`` of stable-baselines3 (its set_parameters half)."""
    model = make_model(model_class).learn(100)
    original = copy.deepcopy(model.get_parameters())
    invalid = {**original, "no_such_object": {"weight": th.zeros(1)}}
    for exact_match in (True, False):
        with pytest.raises(ValueError, match="invalid object name"):
            model.set_parameters(invalid, exact_match=exact_match)
    missing_object = dict(list(original.items())[:-1])
    with pytest.raises(ValueError, match="do not match"):
        model.set_parameters(missing_object, exact_match=True)
    missing_tensor = {name: dict(list(state.items())[:-1]) for name, state in original.items() if "optim" not in name}
    with pytest.raises(RuntimeError, match="Missing key"):
        model.set_parameters({**original, **missing_tensor}, exact_match=True)
    # Every tensor of every object but the optimisers' (SB3 skips their custom layout) perturbed.
    perturbed = {
        name: state if "optim" in name else {key: th.rand_like(value) for key, value in state.items()}
        for name, state in original.items()
    }
    model.set_parameters(perturbed, exact_match=True)
    current = model.get_parameters()
    for name, state in perturbed.items():
        if "optim" not in name:
            for key, value in state.items():
                assert th.equal(current[name][key], value) and not th.allclose(value, original[name][key])


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
@pytest.mark.parametrize("target", ["path", "file"])
def test_save_load(model_class, target, tmp_path):
    """Mirrors ``tests/test_save_load.py::test_save_load`` of stable-baselines3 and of sb3-contrib."""
    model = make_model(model_class).learn(100)
    observations = rollout_observations(model.get_env())
    actions = greedy_actions(model, observations)
    params = copy.deepcopy(model.policy.state_dict())
    if target == "path":
        model.save(tmp_path / "model")  # SB3 adds .zip
        source: Path | io.BytesIO = tmp_path / "model.zip"
    else:
        source = io.BytesIO()
        model.save(source)
        source.seek(0)
    loaded = model_class.load(source, env=model.get_env(), device="cpu")
    assert loaded.device.type == "cpu"
    for key, value in loaded.policy.state_dict().items():
        assert th.equal(value, params[key])
    np.testing.assert_array_equal(greedy_actions(loaded, observations), actions)
    loaded.learn(48, reset_num_timesteps=False)
    assert loaded.num_timesteps == 148


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_exclude_include_saved_params(model_class, tmp_path):
    """Mirrors ``tests/test_save_load.py::test_exclude_include_saved_params`` of stable-baselines3."""
    model = make_model(model_class, verbose=2)
    model.save(tmp_path / "model", exclude=["verbose"])
    assert model_class.load(tmp_path / "model.zip").verbose != 2
    model.save(tmp_path / "model", exclude=["verbose"], include=["verbose"])
    assert model_class.load(tmp_path / "model.zip").verbose == 2


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_save_load_replay_buffer(model_class, tmp_path):
    """Mirrors ``tests/test_save_load.py::test_save_load_replay_buffer`` of stable-baselines3."""
    path = tmp_path / "logs" / "replay_buffer.pkl"
    path.parent.mkdir(parents=True)
    model = make_model(model_class).learn(100)
    saved = model.replay_buffer.storage.state_dict()
    model.save_replay_buffer(path)
    model.replay_buffer = None
    model.load_replay_buffer(path)
    loaded = model.replay_buffer.storage.state_dict()
    assert model.replay_buffer.n_episodes == 4
    for name, value in saved.items():
        np.testing.assert_array_equal(loaded[name], value)
    model.learn(48, reset_num_timesteps=False)  # and training goes on with it


def test_save_load_policy(tmp_path):
    """Mirrors ``tests/test_save_load.py::test_save_load_policy`` of stable-baselines3 (the policy alone)."""
    model = make_model(DRQN).learn(100)
    observations = rollout_observations(model.get_env())
    model.policy.save(tmp_path / "policy.pkl")
    policy = GruQPolicy.load(tmp_path / "policy.pkl")
    for key, value in policy.state_dict().items():
        assert th.equal(value, model.policy.state_dict()[key])
    starts = np.ones(len(observations), bool)
    np.testing.assert_array_equal(
        policy.predict(observations, episode_start=starts)[0], greedy_actions(model, observations)
    )


def test_target_update_interval_survives_a_reload(tmp_path):
    """Mirrors ``tests/test_save_load.py::test_dqn_target_update_interval`` of stable-baselines3."""
    model = make_model(DRQN, make_vec_env(ENV_ID, n_envs=2), target_update_interval=100)
    model.save(tmp_path / "model")
    assert DRQN.load(tmp_path / "model").target_update_interval == 100


@pytest.mark.parametrize("model_class", MODEL_CLASSES)
def test_set_env(model_class):
    """Mirrors ``tests/test_save_load.py::test_set_env`` of stable-baselines3 (a VecEnv, then a gym env)."""
    model = make_model(model_class).learn(48)
    model.set_env(make_vec_env(ENV_ID, n_envs=1))
    model.learn(48)
    model.set_env(gym.make(ENV_ID))  # wrapped into a VecEnv
    model.learn(48)
    assert model.num_timesteps == 48


def test_load_in_a_fresh_process(tmp_path):
    """
    A model loaded by a new Python process acts as the saving one: the part of
    ``tests/test_save_load.py::test_save_load`` of stable-baselines3 that nothing in memory can fake.
    """
    model = make_model(DRQN).learn(100)
    observations = rollout_observations(model.get_env())
    model.save(tmp_path / "model.zip")
    np.save(tmp_path / "observations.npy", observations)
    script = (
        "import json, sys, numpy as np\n"
        "from sb3_ctx.drqn import DRQN\n"
        "model = DRQN.load(sys.argv[1] + '/model.zip', device='cpu')\n"
        "obs = np.load(sys.argv[1] + '/observations.npy')\n"
        "actions, _ = model.predict(obs, episode_start=np.ones(len(obs), bool), deterministic=True)\n"
        "print(json.dumps(actions.tolist()))\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    result = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path)], capture_output=True, text=True, env=env, check=True
    )
    assert json.loads(result.stdout.strip().splitlines()[-1]) == greedy_actions(model, observations).tolist()
