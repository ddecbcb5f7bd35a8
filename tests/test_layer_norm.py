"""``layer_norm``: LayerNorm in the agent network (marl and DRQN) and QMIX's mixer, off by default."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from torch import nn

from marl.algorithms import QMIX, VDN
from marl.controller import MultiAgentController
from marl.experiment import parse_params, run_hyperparameters
from marl.modules import QMixer
from marl.zoo_config import default_conf_path
from sb3_ctx.common.networks import RecurrentQNetwork
from sb3_ctx.drqn import DRQN
from tests.test_drqn import CountingEnv


def layer_norms(module: nn.Module) -> int:
    return sum(isinstance(m, nn.LayerNorm) for m in module.modules())


def test_off_by_default_keeps_the_plain_parameters():
    th.manual_seed(0)
    plain = RecurrentQNetwork(5, 3, 8)
    th.manual_seed(0)
    off = RecurrentQNetwork(5, 3, 8, layer_norm=False)
    assert layer_norms(off) == 0 and not off.layer_norm
    assert plain.state_dict().keys() == off.state_dict().keys()
    assert all(th.equal(a, b) for a, b in zip(plain.state_dict().values(), off.state_dict().values()))
    mixer = QMixer(3, 6)
    assert layer_norms(mixer) == 0
    assert "hyper_w1.2.weight" in mixer.state_dict()  # pymarl's layout: Linear, ReLU, Linear


def test_the_agent_network_normalises_its_hidden_layers():
    network = RecurrentQNetwork(5, 3, 8, layer_norm=True)
    assert layer_norms(network) == 2 and network.layer_norm
    with th.no_grad():
        features = network.features(th.randn(4, 5) * 100)
        head_input = network.head_norm(th.randn(4, 8) * 100)
    # However large the input, a standardised hidden layer (LayerNorm's initial affine) stays bounded.
    assert features.shape == (4, 8) and features.max() < 3.0
    assert th.allclose(head_input.mean(dim=1), th.zeros(4), atol=1e-5)


def test_the_controller_unroll_matches_stepping_with_layer_norm():
    controller = MultiAgentController(2, 3, 3, hidden_dim=8, layer_norm=True)
    inputs = th.randn(5, 4, controller.input_dim)
    reference = controller.agent.unroll(inputs.transpose(0, 1), controller.agent.initial_hidden(4)).transpose(0, 1)
    assert th.allclose(controller.unroll(inputs), reference, atol=1e-6)


@pytest.mark.parametrize("hypernet_layers, expected", [(2, 3), (1, 1)])
def test_qmix_mixer_normalises_its_hidden_layers(hypernet_layers, expected):
    mixer = QMixer(3, 6, hypernet_layers=hypernet_layers, layer_norm=True)
    # Two hypernetworks and the state value with two layers; with one-layer hypernetworks only the state value.
    assert layer_norms(mixer) == expected
    outputs = []
    for norm in (m for m in mixer.modules() if isinstance(m, nn.LayerNorm)):
        norm.register_forward_hook(lambda module, inputs, output: outputs.append(output))
    q_tot = mixer(th.randn(4, 3), th.randn(4, 6) * 100)
    # Every norm runs in the forward pass and standardises its hidden layer, however large the state.
    assert q_tot.shape == (4,) and len(outputs) == expected
    for output in outputs:
        assert th.allclose(output.mean(dim=-1), th.zeros(4), atol=1e-5)


def test_the_algorithms_pass_the_option_and_save_it(tmp_path):
    model = QMIX("spread-3", seed=0, hidden_dim=8, layer_norm=True)
    assert layer_norms(model.controller.agent) == 2 and layer_norms(model.learner.mixer) == 3
    assert layer_norms(model.learner.target_agent) == 2
    with th.no_grad():  # weights a model built from the same seed does not have, so loading must restore them
        for parameter in [*model.controller.agent.parameters(), *model.learner.mixer.parameters()]:
            parameter.add_(th.randn_like(parameter))
    model.save(tmp_path / "model.zip")
    loaded = QMIX.load(tmp_path / "model.zip")
    assert loaded.layer_norm and layer_norms(loaded.controller.agent) == 2
    obs = np.random.default_rng(0).normal(size=(3, model.obs_dim)).astype(np.float32)
    for part in ("agent", "mixer"):
        for name, tensor in model.learner.state_dict()[part].items():
            assert th.equal(loaded.learner.state_dict()[part][name], tensor), (part, name)
    # Greedy: at step 0 a model explores with probability 1, which would compare two equal random draws.
    greedy = [m.predict(obs, deterministic=True)[0] for m in (model, loaded)]
    np.testing.assert_array_equal(greedy[0], greedy[1])
    assert layer_norms(VDN("spread-3", seed=0, hidden_dim=8).controller.agent) == 0


def test_the_cli_params_reach_the_constructor():
    hyperparameters, _ = run_hyperparameters(
        "qmix", "spread-3", "none", default_conf_path("qmix"), parse_params(["layer_norm:true"])
    )
    assert hyperparameters["layer_norm"] is True


def test_drqn_takes_it_as_a_policy_argument(tmp_path):
    model = DRQN(CountingEnv(3), replay_buffer_kwargs=dict(max_episode_length=4), policy_kwargs={"layer_norm": True})
    assert layer_norms(model.q_net) == 2 and layer_norms(model.q_net_target) == 2
    # The fused training unroll goes through the norms too.
    obs = th.randn(2, 4, 2)
    stepped = model.q_net.unroll(obs, model.q_net.initial_hidden(2))
    assert th.allclose(model.policy.sequence_q_values(obs), stepped, atol=1e-6)
    model.save(tmp_path / "drqn.zip")
    assert layer_norms(DRQN.load(tmp_path / "drqn.zip").q_net) == 2
