"""``time_limit_bootstrap``: the time limit bootstraps (default) or is terminal, for the marl learners and DRQN."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from marl.algorithms import QMIX
from marl.controller import MultiAgentController
from marl.experiment import parse_params, run_hyperparameters
from marl.learners import QLearner, episode_ends
from marl.modules import VDNMixer
from marl.zoo_config import default_conf_path
from sb3_ctx.common.episode_storage import EpisodeBatch
from sb3_ctx.drqn import DRQN
from tests.test_drqn import CountingEnv, add_episode
from tests.test_marl_learners import episode_batch

N_AGENTS, OBS_DIM, N_ACTIONS = 2, 3, 3


def constant_q_learner(mixer: VDNMixer | None, time_limit_bootstrap: bool) -> QLearner:
    """A learner whose every agent has Q(o, a) = [1, 3, 2][a], so a bootstrapped next value is 3 per agent."""
    controller = MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8)
    with th.no_grad():
        for param in controller.agent.parameters():
            param.zero_()
        controller.agent.q_head.bias.copy_(th.tensor([1.0, 3.0, 2.0]))
    return QLearner(controller, mixer, gamma=0.5, standardise_rewards=False, time_limit_bootstrap=time_limit_bootstrap)


def mixed_batch() -> EpisodeBatch:
    """Episode 0: 4 steps cut by the time limit; episode 1: terminated after 2 steps; episode 2: cut after 3."""
    return episode_batch([(4, None, False), (2, None, True), (3, None, False)], max_length=4)


def test_episode_ends_marks_the_last_real_step():
    filled = np.array([[True, True, True], [True, False, False], [True, True, False]])
    expected = np.array([[False, False, True], [True, False, False], [False, True, False]])
    np.testing.assert_array_equal(episode_ends(filled), expected)


@pytest.mark.parametrize("mixer", [VDNMixer(), None], ids=["vdn", "iql"])
def test_a_terminal_time_limit_changes_the_target_exactly_at_truncated_steps(mixer):
    batch = mixed_batch()
    bootstrapped = constant_q_learner(mixer, True).compute_td(batch)
    terminal = constant_q_learner(mixer, False).compute_td(batch)
    # Time-major [T, batch(, agent)]: the truncated episodes' last steps are (3, 0) and (2, 2).
    truncated = np.zeros((4, 3), dtype=bool)
    truncated[3, 0] = truncated[2, 2] = True
    mask = bootstrapped.mask.bool().numpy()
    differs = ~np.isclose(bootstrapped.targets.numpy(), terminal.targets.numpy()) & mask
    expanded = truncated if mixer is not None else np.repeat(truncated[..., None], N_AGENTS, axis=-1)
    np.testing.assert_array_equal(differs, expanded)
    # There the target is the reward alone: the bootstrap (gamma * next value) is gone.
    next_value = 0.5 * (3.0 * N_AGENTS if mixer is not None else 3.0)
    gap = (bootstrapped.targets - terminal.targets).numpy()[expanded]
    np.testing.assert_allclose(gap, next_value, rtol=1e-6)
    assert th.equal(bootstrapped.chosen, terminal.chosen)


def test_the_algorithm_passes_the_option_and_saves_it(tmp_path):
    model = QMIX("spread-3", seed=0, hidden_dim=8, time_limit_bootstrap=False)
    assert model.learner.time_limit_bootstrap is False
    model.save(tmp_path / "model.zip")
    assert QMIX.load(tmp_path / "model.zip").learner.time_limit_bootstrap is False
    assert QMIX("spread-3", seed=0, hidden_dim=8).learner.time_limit_bootstrap is True
    with pytest.raises(ValueError, match="time_limit_bootstrap"):
        QMIX("spread-3", time_limit_bootstrap="no")


@pytest.mark.parametrize("algo, env", [("qmix", "spread-3"), ("drqn", "spread-1")])
def test_the_cli_params_reach_the_constructor(algo, env):
    params = parse_params(["time_limit_bootstrap:false"])
    hyperparameters, _ = run_hyperparameters(algo, env, "none", default_conf_path(algo), params)
    assert hyperparameters["time_limit_bootstrap"] is False


@pytest.mark.parametrize("bootstrap", [True, False])
def test_drqn_stores_a_time_limit_end_as_terminal_only_without_bootstrap(bootstrap):
    model = DRQN(
        CountingEnv(3),
        replay_buffer_kwargs=dict(max_episode_length=4),
        sequence_length=4,
        time_limit_bootstrap=bootstrap,
        seed=0,
    )
    buffer = model.replay_buffer
    add_episode(buffer, 0, 4, truncated=True)
    add_episode(buffer, 1, 2, truncated=False)  # a real termination
    np.testing.assert_array_equal(buffer.storage.terminated[:2], [not bootstrap, True])
    samples = buffer._get_samples(np.array([0, 1]))
    dones = samples.dones.numpy()
    assert dones[1, 1] == 1.0 and dones[0, 3] == (0.0 if bootstrap else 1.0)
    assert dones.sum() == (1.0 if bootstrap else 2.0)


def test_drqn_refuses_the_buffer_flag_it_owns():
    with pytest.raises(ValueError, match="time_limit_bootstrap"):
        DRQN(CountingEnv(3), replay_buffer_kwargs=dict(max_episode_length=4, handle_timeout_termination=False))
