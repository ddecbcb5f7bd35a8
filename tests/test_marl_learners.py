"""Mixers, controller inputs and the TD learner of the marl package, on small hand-made batches."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch as th

from marl.controller import LinearSchedule, MultiAgentController
from marl.learners import QLearner, td_targets
from marl.modules import QMixer, VDNMixer
from sb3_ctx.common.episode_storage import EpisodeBatch, EpisodeStorage
from sb3_ctx.prompting.trajectory import Trajectory

N_AGENTS, OBS_DIM, N_ACTIONS = 2, 3, 3


def constant_q_controller(q_per_action: list[float]) -> MultiAgentController:
    """A controller whose every agent has Q(o, a) = q_per_action[a] whatever it observes."""
    controller = MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8)
    with th.no_grad():
        for param in controller.agent.parameters():
            param.zero_()
        controller.agent.q_head.bias.copy_(th.tensor(q_per_action))
    return controller


def episode_batch(episodes: list[tuple[int, list[float] | None, bool]], max_length: int) -> EpisodeBatch:
    """
    A padded batch of random episodes, one per ``(length, rewards, terminated)``; rewards ``None`` are drawn
    (after the episode's observations and actions) from the same generator.
    """
    storage = EpisodeStorage(
        capacity=4, max_length=max_length, n_agents=N_AGENTS, obs_dim=OBS_DIM, state_dim=N_AGENTS * OBS_DIM
    )
    rng = np.random.default_rng(0)
    for length, rewards, terminated in episodes:
        obs = rng.normal(size=(length + 1, N_AGENTS, OBS_DIM))
        actions = rng.integers(0, N_ACTIONS, size=(length, N_AGENTS))
        drawn = rng.normal(size=length) if rewards is None else np.array(rewards)
        storage.add(
            Trajectory(
                obs=obs, state=obs.reshape(length + 1, -1), actions=actions, rewards=drawn, terminated=terminated
            )
        )
    return storage.batch(np.arange(len(episodes)))


def hand_batch() -> EpisodeBatch:
    """Episode 0: 3 steps, cut by the time limit. Episode 1: 2 steps, then a terminal state (padded to 3)."""
    return episode_batch([(3, [1.0, 2.0, 3.0], False), (2, [-1.0, 4.0], True)], max_length=3)


# ---- mixers ------------------------------------------------------------------------------------------


def test_qmix_is_monotonic_in_every_agent_utility():
    mixer = QMixer(n_agents=4, state_dim=7, embed_dim=32, hypernet_hidden_dim=64)
    agent_qs = th.randn(16, 5, 4, requires_grad=True) * 10
    agent_qs.retain_grad()
    states = th.randn(16, 5, 7) * 3
    q_tot = mixer(agent_qs, states)
    assert q_tot.shape == (16, 5)
    # Each Q_tot[b, t] depends only on agent_qs[b, t], so the gradient of the sum is the per-sample dQ_tot/dQ_i.
    q_tot.sum().backward()
    assert (agent_qs.grad >= 0).all()
    assert (agent_qs.grad > 0).any()


def test_qmix_depends_on_the_state_and_has_a_state_value():
    mixer = QMixer(n_agents=2, state_dim=3)
    agent_qs = th.zeros(4, 2)
    states = th.randn(4, 3)
    # With all utilities zero, Q_tot is the hypernetwork bias path plus V(s): it must vary with the state.
    q_tot = mixer(agent_qs, states)
    assert q_tot.shape == (4,)
    assert q_tot.std() > 0


def test_vdn_is_the_sum_of_the_agent_utilities():
    agent_qs = th.tensor([[1.0, -2.0, 0.5], [3.0, 3.0, 3.0]])
    assert th.allclose(VDNMixer()(agent_qs, th.zeros(2, 9)), th.tensor([-0.5, 9.0]))


# ---- controller --------------------------------------------------------------------------------------


def test_linear_schedule_anneals_then_stays_flat():
    schedule = LinearSchedule(1.0, 0.05, 50_000)
    assert schedule(0) == 1.0
    assert schedule(25_000) == pytest.approx(0.525)
    assert schedule(50_000) == pytest.approx(0.05)
    assert schedule(80_000) == pytest.approx(0.05)


def test_sequence_inputs_hold_observation_last_action_and_agent_id():
    controller = MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS)
    obs = th.arange(3 * 1 * N_AGENTS * OBS_DIM, dtype=th.float32).view(3, 1, N_AGENTS, OBS_DIM)
    actions = th.tensor([[[2, 0]], [[1, 1]]])
    inputs = controller.sequence_inputs(obs, actions).view(3, N_AGENTS, -1)
    assert controller.input_dim == OBS_DIM + N_ACTIONS + N_AGENTS
    assert th.equal(inputs[..., :OBS_DIM], obs[:, 0])
    last = inputs[..., OBS_DIM : OBS_DIM + N_ACTIONS]
    assert th.equal(last[0], th.zeros(N_AGENTS, N_ACTIONS))
    assert th.equal(last[1], th.tensor([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
    assert th.equal(last[2], th.tensor([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]))
    assert th.equal(inputs[..., OBS_DIM + N_ACTIONS :], th.eye(N_AGENTS).expand(3, -1, -1))


def step_and_unroll(controller: MultiAgentController, n_envs: int = 1) -> tuple[np.ndarray, th.Tensor]:
    """:return: Q-values of 5 random steps acted one at a time ``[5, n_envs, n_agents, n_actions]``, and the same
    episode's Q-values from the training unroll (with its graph)."""
    rng = np.random.default_rng(1)
    n_agents, obs_dim, n_actions = controller.n_agents, controller.obs_dim, controller.n_actions
    obs = rng.normal(size=(5, n_envs, n_agents, obs_dim)).astype(np.float32)
    actions = rng.integers(0, n_actions, size=(4, n_envs, n_agents))
    hidden, last, stepped = controller.initial_hidden(n_envs), np.full((n_envs, n_agents), -1), []
    for t in range(5):
        q, hidden = controller.q_values(obs[t], last, hidden)
        stepped.append(q)
        if t < 4:
            last = actions[t]
    inputs = controller.sequence_inputs(th.from_numpy(obs), th.from_numpy(actions))
    return np.stack(stepped), controller.unroll(inputs).view(5, n_envs, n_agents, n_actions)


def test_acting_step_by_step_sees_what_training_unrolls():
    stepped, unrolled = step_and_unroll(MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=16))
    np.testing.assert_allclose(stepped, unrolled.detach().numpy(), rtol=1e-5, atol=1e-6)


def test_sequence_unroll_matches_the_shared_network_and_trains_its_cell():
    controller = MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=16)
    inputs = th.randn(7, 6, controller.input_dim)
    reference = controller.agent.unroll(inputs.transpose(0, 1), controller.agent.initial_hidden(6)).transpose(0, 1)
    fast = controller.unroll(inputs)
    assert th.allclose(fast, reference, atol=1e-6)
    fast.sum().backward()
    assert controller.agent.rnn.weight_hh.grad is not None and controller.agent.rnn.weight_hh.grad.abs().sum() > 0


def test_epsilon_greedy_selection():
    controller = MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS)
    q = np.zeros((200, N_AGENTS, N_ACTIONS))
    q[..., 2] = 1.0
    rng = np.random.default_rng(0)
    assert (controller.select_actions(q, 0.0, rng) == 2).all()
    random = controller.select_actions(q, 1.0, rng)
    assert set(np.unique(random)) == {0, 1, 2}


# ---- TD targets and loss ----------------------------------------------------------------------------


def test_td_targets_stop_at_termination_only():
    rewards = th.tensor([1.0, 2.0, 3.0])
    terminated = th.tensor([False, False, True])
    next_values = th.tensor([10.0, 20.0, 30.0])
    # 1 + 0.5*10, 2 + 0.5*20, and no bootstrap through the terminal state.
    assert th.allclose(td_targets(rewards, terminated, next_values, 0.5), th.tensor([6.0, 12.0, 3.0]))
    per_agent = td_targets(rewards, terminated, next_values[:, None].repeat(1, 2), 0.5)
    assert th.allclose(per_agent, th.tensor([[6.0, 6.0], [12.0, 12.0], [3.0, 3.0]]))


@pytest.mark.parametrize("double_q", [True, False])
def test_vdn_targets_mask_padding_and_bootstrap_through_truncation(double_q: bool):
    # Q(o, a) = [1, 3, 2] for every agent: the best next action is worth 3, so next Q_tot = 3 + 3 = 6.
    learner = QLearner(constant_q_controller([1.0, 3.0, 2.0]), VDNMixer(), gamma=0.5, standardise_rewards=False)
    learner.double_q = double_q
    batch = hand_batch()
    terms = learner.compute_td(batch)
    # Time-major [T, batch]. Episode 0 (truncated): r + 0.5 * 6 at every step, including the last one.
    # Episode 1 (terminated at step 1): -1 + 3 = 2, then 4 with no bootstrap; step 2 is padding.
    assert th.allclose(terms.targets[:, 0], th.tensor([4.0, 5.0, 6.0]))
    assert th.allclose(terms.targets[:2, 1], th.tensor([2.0, 4.0]))
    assert th.equal(terms.mask, th.tensor([[1.0, 1.0], [1.0, 1.0], [1.0, 0.0]]))
    chosen = np.array([1.0, 3.0, 2.0])[batch.actions].sum(axis=-1).T
    np.testing.assert_allclose(terms.chosen.detach().numpy() * terms.mask.numpy(), chosen * terms.mask.numpy())


def test_iql_targets_are_per_agent_against_the_team_reward():
    learner = QLearner(constant_q_controller([1.0, 3.0, 2.0]), None, gamma=0.5, standardise_rewards=False)
    terms = learner.compute_td(hand_batch())
    assert terms.targets.shape == (3, 2, N_AGENTS)
    # Each agent's next value is 3: episode 0 gives r + 1.5; episode 1 gives -1 + 1.5, then 4 (terminal).
    assert th.allclose(terms.targets[:, 0], th.tensor([[2.5, 2.5], [3.5, 3.5], [4.5, 4.5]]))
    assert th.allclose(terms.targets[:2, 1], th.tensor([[0.5, 0.5], [4.0, 4.0]]))
    assert terms.mask.shape == (3, 2, N_AGENTS) and terms.mask[2, 1].sum() == 0


def test_padded_steps_do_not_change_the_loss():
    batch = hand_batch()
    # Garbage in every padded slot of episode 1 (step 2 and the observation after it).
    noisy = EpisodeBatch(
        obs=batch.obs.copy(),
        state=batch.state.copy(),
        actions=batch.actions.copy(),
        rewards=batch.rewards.copy(),
        terminated=batch.terminated,
        filled=batch.filled,
    )
    noisy.obs[1, 3] = 50.0
    noisy.state[1, 3] = -50.0
    noisy.actions[1, 2] = 2
    noisy.rewards[1, 2] = 1000.0
    learner = QLearner(MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8), QMixer(N_AGENTS, 6))
    twin = copy.deepcopy(learner)
    twin.reward_rms = None
    learner.reward_rms = None
    assert learner.train(batch, 0)["loss"] == pytest.approx(twin.train(noisy, 0)["loss"], rel=1e-6)


def test_hard_target_update_every_interval_episodes():
    learner = QLearner(MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8), QMixer(N_AGENTS, 6))
    learner.target_update_interval = 10
    initial = copy.deepcopy(learner.target_agent.state_dict())
    batch = hand_batch()
    learner.train(batch, episode_num=9)
    assert all(th.equal(initial[k], v) for k, v in learner.target_agent.state_dict().items())
    learner.train(batch, episode_num=10)
    online = learner.controller.agent.state_dict()
    assert all(th.equal(online[k], v) for k, v in learner.target_agent.state_dict().items())
    assert all(th.equal(learner.mixer.state_dict()[k], v) for k, v in learner.target_mixer.state_dict().items())
    assert learner.last_target_update_episode == 10


def test_soft_target_update_moves_by_tau():
    learner = QLearner(MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8), VDNMixer(), tau=0.25)
    with th.no_grad():
        for param in learner.target_agent.parameters():
            param.fill_(1.0)
        for param in learner.controller.agent.parameters():
            param.fill_(3.0)
    learner.update_targets(learner.tau)
    # 1 + 0.25 * (3 - 1)
    assert all(th.allclose(p, th.full_like(p, 1.5)) for p in learner.target_agent.parameters())


def test_train_clips_gradients_and_standardises_rewards():
    learner = QLearner(MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8), QMixer(N_AGENTS, 6))
    learner.max_grad_norm = 1e-3
    stats = learner.train(hand_batch(), 0)
    assert set(stats) == {"loss", "td_error_abs", "q_taken_agent_mean", "target_agent_mean", "grad_norm"}
    # The reported norm is the one before clipping; the gradients the optimiser used were clipped to 1e-3.
    assert stats["grad_norm"] > 1e-3
    clipped = th.sqrt(sum((p.grad**2).sum() for p in learner.params))
    assert clipped == pytest.approx(1e-3, rel=1e-3)
    # Only the 5 real rewards (1, 2, 3, -1, 4; mean 1.8) enter the running statistics.
    assert learner.reward_rms.mean == pytest.approx(1.8, rel=1e-3)


def test_learner_state_dict_round_trip():
    learner = QLearner(MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8), QMixer(N_AGENTS, 6))
    learner.train(hand_batch(), 0)
    other = QLearner(MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8), QMixer(N_AGENTS, 6))
    other.load_state_dict(learner.state_dict())
    batch = hand_batch()
    with th.no_grad():
        a, b = learner.compute_td(batch), other.compute_td(batch)
    assert th.equal(a.chosen, b.chosen) and th.equal(a.targets, b.targets)
    assert other.n_updates == 1 and other.reward_rms.count == learner.reward_rms.count
