"""Action masks in the multi-agent learners: acting, prompting, storage and the TD target honour them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch as th
from test_marl_learners import N_ACTIONS, N_AGENTS, OBS_DIM, constant_q_controller, hand_batch

from marl.algorithms import IQL, QMIX
from marl.controller import MultiAgentController, is_available, nth_available
from marl.learners import QLearner
from marl.modules import VDNMixer
from marl.runner import ParallelRunner
from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.envs import make_task, make_vec_task
from sb3_ctx.envs.vector import Mpe2VecTask
from sb3_ctx.prompting.trajectory import Trajectory


def random_masks(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Random int8 masks with at least one available action per row."""
    masks = (rng.random(shape) < 0.4).astype(np.int8)
    rows = np.flatnonzero(masks.reshape(-1, shape[-1]).sum(axis=1) == 0)
    flat = masks.reshape(-1, shape[-1])
    flat[rows, rng.integers(shape[-1], size=len(rows))] = 1
    return masks


def test_property_a_masked_action_is_never_taken() -> None:
    """Random masks, Q-values, epsilons and guidance: every chosen action is available."""
    rng = np.random.default_rng(0)
    controller = MultiAgentController(3, 4, 7, hidden_dim=8)
    for _ in range(300):
        n_envs = int(rng.integers(1, 6))
        masks = random_masks(rng, (n_envs, 3, 7))
        guide = rng.integers(-1, 7, size=(n_envs, 3))
        kind = rng.choice(["none", "exploration_actions", "greedy_actions"])
        guidance = {} if kind == "none" else {str(kind): guide}
        actions = controller.select_actions(
            rng.normal(size=(n_envs, 3, 7)), float(rng.choice([0.0, 0.3, 1.0])), rng, avail_actions=masks, **guidance
        )
        assert is_available(masks, actions).all()


def test_masked_random_actions_are_uniform_over_the_available_ones() -> None:
    avail = np.array([[0, 1, 0, 1, 1]], dtype=bool)
    picks = nth_available(np.repeat(avail, 30_000, axis=0), np.random.default_rng(1).random(30_000))
    counts = np.bincount(picks, minlength=5) / 30_000
    np.testing.assert_allclose(counts, [0, 1 / 3, 0, 1 / 3, 1 / 3], atol=0.015)
    # All available: exactly the unmasked draw floor(pick * n_actions).
    pick = np.random.default_rng(2).random(1000)
    np.testing.assert_array_equal(nth_available(np.ones((1000, 5), bool), pick), (pick * 5).astype(np.int64))


def test_all_ones_masks_change_nothing() -> None:
    controller = MultiAgentController(2, 3, 4, hidden_dim=8)
    q = np.random.default_rng(3).normal(size=(5, 2, 4))
    plain = controller.select_actions(q, 0.5, np.random.default_rng(9))
    masked = controller.select_actions(q, 0.5, np.random.default_rng(9), avail_actions=np.ones((5, 2, 4), np.int8))
    np.testing.assert_array_equal(plain, masked)


def test_greedy_action_is_the_best_available_and_guidance_that_is_not_available_is_ignored() -> None:
    controller = MultiAgentController(1, 3, 3, hidden_dim=8)
    q = np.array([[[5.0, 1.0, 2.0]]])
    masks = np.array([[[0, 1, 1]]], dtype=np.int8)
    rng = np.random.default_rng(0)
    assert controller.select_actions(q, 0.0, rng, avail_actions=masks).item() == 2
    assert controller.select_actions(q, 0.0, rng, greedy_actions=np.array([[0]]), avail_actions=masks).item() == 2
    assert controller.select_actions(q, 0.0, rng, greedy_actions=np.array([[1]]), avail_actions=masks).item() == 1
    with pytest.raises(ValueError, match="at least one available action"):
        controller.select_actions(q, 0.0, rng, avail_actions=np.zeros((1, 1, 3), np.int8))


@pytest.mark.parametrize("double_q", [True, False])
def test_target_maximises_over_the_next_states_available_actions(double_q: bool) -> None:
    # Q(o, a) = [1, 3, 2]: with action 1 masked in every next state, the best next value is 2, not 3.
    learner = QLearner(constant_q_controller([1.0, 3.0, 2.0]), VDNMixer(), gamma=0.5, standardise_rewards=False)
    learner.double_q = double_q
    batch = hand_batch()
    masks = np.ones((*batch.obs.shape[:3], N_ACTIONS), dtype=bool)
    masks[..., 1] = False
    terms = learner.compute_td(dataclasses.replace(batch, avail_actions=masks))
    # Episode 0 (truncated): r + 0.5 * (2 + 2) at every step; episode 1: -1 + 2, then 4 (terminal).
    assert th.allclose(terms.targets[:, 0], th.tensor([3.0, 4.0, 5.0]))
    assert th.allclose(terms.targets[:2, 1], th.tensor([1.0, 4.0]))


def test_storage_keeps_masks_pads_them_available_and_round_trips() -> None:
    storage = EpisodeStorage(3, 4, N_AGENTS, OBS_DIM, N_AGENTS * OBS_DIM, state_from_obs=True, n_actions=N_ACTIONS)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3, N_AGENTS, OBS_DIM))
    masks = random_masks(rng, (3, N_AGENTS, N_ACTIONS)).astype(bool)
    episode = Trajectory(obs, obs.reshape(3, -1), np.zeros((2, N_AGENTS), int), np.ones(2), False, masks)
    storage.add(episode)
    batch = storage.batch(np.array([0]))
    np.testing.assert_array_equal(batch.avail_actions[0], masks)
    padded = storage.avail_actions[0, 3:]
    assert padded.all()
    copy = EpisodeStorage.from_state_dict(storage.state_dict())
    np.testing.assert_array_equal(copy.avail_actions, storage.avail_actions)
    with pytest.raises(ValueError, match="action masks"):
        storage.add(dataclasses.replace(episode, avail_actions=None))
    assert EpisodeStorage(3, 4, N_AGENTS, OBS_DIM, 6).avail_actions is None  # MPE: none stored


def test_runner_records_masks_and_the_prompters_unavailable_action_is_never_executed() -> None:
    class AlwaysLoad:  # a predictor in control everywhere that always wants LOAD (lbf's action 5)
        prompt_style = "prefix"

        def act(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return np.full(obs.shape[:2], 5), np.ones(obs.shape[0], dtype=bool)

        def observe(self, next_obs: np.ndarray) -> None:
            return

        def episode_start(self, env_mask: np.ndarray | None = None) -> None:
            return

    vec = make_vec_task("lbf-5x5-2p-1f", 3, episode_limit=6)
    controller = MultiAgentController(vec.n_agents, vec.obs_dim, vec.n_actions, hidden_dim=8)
    runner = ParallelRunner(vec, controller, prompter=AlwaysLoad())
    episodes = runner.collect_episodes(6, epsilon=0.5, rng=np.random.default_rng(0), seed=0)
    loads = 0
    for episode in episodes:
        assert episode.avail_actions.shape == (episode.length + 1, 2, 6)
        taken = np.take_along_axis(episode.avail_actions[:-1], episode.actions[..., None], axis=-1)
        assert taken.all()
        loads += int((episode.actions == 5).sum())
    assert 0 < loads < sum(e.length for e in episodes) * 2  # LOAD where it was available, not elsewhere


def test_mpe_runs_keep_no_masks() -> None:
    vec = make_vec_task("spread-3", 2)
    assert not vec.has_action_masks and not Mpe2VecTask.from_tasks([make_task("spread-2")]).has_action_masks
    runner = ParallelRunner(vec, MultiAgentController(3, vec.obs_dim, 5, hidden_dim=8))
    (episode,) = runner.collect_episodes(1, 1.0, np.random.default_rng(0), seed=0)
    assert episode.avail_actions is None


@pytest.mark.parametrize("algorithm", [QMIX, IQL])
def test_qmix_and_iql_train_on_lbf_and_save_and_load(algorithm: type, tmp_path) -> None:
    model = algorithm(
        "lbf-5x5-2p-1f", seed=0, n_envs=2, batch_size=4, buffer_size=20, hidden_dim=8, epsilon_anneal_time=200
    )
    model.learn(300)
    assert model.learner.n_updates > 0 and model.episode_storage.avail_actions is not None
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    loaded = algorithm.load(tmp_path / "model.zip")
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    size = len(model.episode_storage)
    np.testing.assert_array_equal(
        loaded.episode_storage.avail_actions[:size], model.episode_storage.avail_actions[:size]
    )
    task = make_task("lbf-5x5-2p-1f")
    obs, _, _ = task.reset(seed=1)
    for a, b in zip(model.controller.agent.parameters(), loaded.controller.agent.parameters()):
        assert th.equal(a, b)
    masks = task.avail_actions()
    actions, _ = loaded.predict(obs, action_masks=masks)
    assert is_available(masks, actions).all()
