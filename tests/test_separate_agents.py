"""``share_agent_network: false``: one recurrent Q-network per agent (epymarl's non-shared agents)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from marl import IQL, QMIX
from marl.controller import MultiAgentController
from marl.modules.agents import SeparateAgentNetworks
from tests.test_marl_learners import step_and_unroll

N_AGENTS, OBS_DIM, N_ACTIONS = 3, 4, 5


def separate_controller() -> MultiAgentController:
    th.manual_seed(0)
    return MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8, share_agent_network=False)


def test_each_agents_rows_go_through_its_own_network():
    controller = separate_controller()
    agents = controller.agent
    assert isinstance(agents, SeparateAgentNetworks) and len(agents.networks) == N_AGENTS
    inputs = th.randn(2 * N_AGENTS, controller.input_dim)  # 2 envs, agents running fastest
    hidden = th.randn(2 * N_AGENTS, 8)
    q, next_hidden = agents(inputs, hidden)
    for agent, network in enumerate(agents.networks):
        expected_q, expected_hidden = network(inputs[agent::N_AGENTS], hidden[agent::N_AGENTS])
        assert th.allclose(q[agent::N_AGENTS], expected_q) and th.allclose(
            next_hidden[agent::N_AGENTS], expected_hidden
        )
    # The networks are independent: the same input gives different Q-values to different agents.
    same = th.zeros(N_AGENTS, controller.input_dim)
    q_same, _ = agents(same, agents.initial_hidden(N_AGENTS))
    assert not th.allclose(q_same[0], q_same[1])


def test_acting_step_by_step_sees_what_training_unrolls_and_every_network_trains():
    controller = separate_controller()
    stepped, unrolled = step_and_unroll(controller, n_envs=2)
    np.testing.assert_allclose(stepped, unrolled.detach().numpy(), rtol=1e-5, atol=1e-6)
    unrolled.sum().backward()
    assert all(net.rnn.weight_hh.grad.abs().sum() > 0 for net in controller.agent.networks)


@pytest.mark.parametrize("algo", [QMIX, IQL])
def test_a_model_without_sharing_trains_saves_and_loads(algo, tmp_path):
    model = algo("spread-3", seed=0, hidden_dim=8, batch_size=4, share_agent_network=False)
    before = [p.detach().clone() for p in model.controller.agent.parameters()]
    model.learn(300)
    after = list(model.controller.agent.parameters())
    assert sum(p.numel() for p in after) == N_AGENTS * sum(
        p.numel() for p in model.controller.agent.networks[0].parameters()
    )
    assert all(not th.equal(a, b) for a, b in zip(before, after))
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip")
    assert loaded.share_agent_network is False
    obs = np.random.default_rng(0).normal(size=(1, 3, model.obs_dim)).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="share_agent_network must be True or False"):
        algo("spread-3", share_agent_network="no")
