"""The paper-era baseline (issue 14): pymarl's RMSprop, the one-layer hypernetwork, and its zoo configs."""

from __future__ import annotations

import pytest
import torch as th
from torch import nn

from marl import IQL, QMIX
from marl.modules.mixers import QMixer
from marl.zoo_config import ZOO_CONFIG_DIR, read_yaml, resolve_hyperparameters

FAST = dict(batch_size=4, buffer_size=50, hidden_dim=8)


def test_rmsprop_takes_pymarls_alpha_and_eps_and_adam_stays_the_default():
    model = QMIX("spread-3", seed=0, optimizer="rmsprop", optim_alpha=0.9, optim_eps=1e-3, **FAST)
    optimizer = model.learner.optimizer
    assert isinstance(optimizer, th.optim.RMSprop)
    assert (optimizer.defaults["alpha"], optimizer.defaults["eps"]) == (0.9, 1e-3)
    assert isinstance(QMIX("spread-3", seed=0, **FAST).learner.optimizer, th.optim.Adam)


def test_a_bad_optimizer_names_the_valid_ones():
    with pytest.raises(ValueError, match=r"optimizer must be one of \['adam', 'rmsprop'\]"):
        IQL("spread-3", optimizer="sgd")


def test_one_layer_hypernetworks_are_linear_and_keep_qmix_monotonic():
    mixer = QMixer(n_agents=3, state_dim=6, embed_dim=4, hypernet_layers=1)
    assert isinstance(mixer.hyper_w1, nn.Linear) and isinstance(mixer.hyper_w2, nn.Linear)
    assert isinstance(QMixer(3, 6, 4).hyper_w1, nn.Sequential)
    qs = th.randn(16, 3, requires_grad=True)
    mixer(qs, th.randn(16, 6)).sum().backward()
    assert (qs.grad >= 0).all()
    with pytest.raises(ValueError, match="hypernet_layers must be 1 or 2"):
        QMIX("spread-3", hypernet_layers=3)


def test_optimizer_and_hypernetwork_survive_save_and_load(tmp_path):
    model = QMIX("spread-3", seed=0, optimizer="rmsprop", hypernet_layers=1, **FAST)
    model.learn(300)
    model.save(tmp_path / "model.zip")
    loaded = QMIX.load(tmp_path / "model.zip")
    assert isinstance(loaded.learner.optimizer, th.optim.RMSprop) and loaded.hypernet_layers == 1
    saved, restored = model.learner.optimizer.state_dict()["state"], loaded.learner.optimizer.state_dict()["state"]
    assert restored.keys() == saved.keys() and len(saved) > 0
    for index, moments in saved.items():
        assert th.equal(restored[index]["square_avg"], moments["square_avg"]), index


@pytest.mark.parametrize("algo", [QMIX, IQL])
def test_paper_era_configs_are_complete_and_share_everything_but_the_prompting(algo):
    data = read_yaml(ZOO_CONFIG_DIR / "paper-era" / f"{algo.__name__.lower()}.yml")
    params, steps = resolve_hyperparameters(data, "spread-3", algo)
    assert steps == 300_000
    assert params["optimizer"] == "rmsprop" and params["n_envs"] == 8 and not params["standardise_rewards"]
    assert params["prompt_config"]["preset"] == "paper"
    plain = {k: v for k, v in params.items() if k != "prompt_config"}
    model = algo("spread-3", seed=0, **plain)  # every key is a constructor argument
    assert model.n_envs == 8 and model.optimizer == "rmsprop"
