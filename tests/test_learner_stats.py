"""The learner's logged means are per agent (pymarl's ``q_taken_mean``), with a mixer and without."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from marl.controller import MultiAgentController
from marl.learners import QLearner
from marl.modules import VDNMixer
from tests.test_time_limit import N_ACTIONS, N_AGENTS, OBS_DIM, mixed_batch


@pytest.mark.parametrize("mixer", [VDNMixer(), None], ids=["vdn", "iql"])
def test_q_taken_and_target_means_are_per_agent(mixer):
    controller = MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8)
    learner = QLearner(controller, mixer, standardise_rewards=False)
    learner.optimizer.param_groups[0]["lr"] = 0.0  # the statistics of the batch as it is
    batch = mixed_batch()
    with th.no_grad():
        terms = learner.compute_td(batch)
    stats = learner.train(batch, 0)
    # With VDN, Q_tot is the sum of the agents' utilities: per agent it is that sum over the agents.
    agents = N_AGENTS if mixer is not None else 1
    n_real = terms.mask.sum().item()
    expected_q = (terms.chosen * terms.mask).sum().item() / (n_real * agents)
    expected_target = (terms.targets * terms.mask).sum().item() / (n_real * agents)
    assert stats["q_taken_agent_mean"] == pytest.approx(expected_q, rel=1e-5)
    assert stats["target_agent_mean"] == pytest.approx(expected_target, rel=1e-5)
    assert "q_taken_mean" not in stats and np.isfinite(stats["loss"])
