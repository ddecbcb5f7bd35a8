"""What the learner learns from prompted episodes: separate buffers, margin loss, n-step targets, roll-in, TD masks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch as th

from marl import IQL, QMIX, VDN
from marl.callbacks import MultiAgentEvalCallback
from marl.controller import MultiAgentController
from marl.experiment import parse_params, run_hyperparameters
from marl.learners import QLearner, margin_loss, n_step_targets, standardised_returns, td_targets
from marl.modules import VDNMixer
from marl.zoo_config import default_conf_path
from sb3_ctx.common.episode_storage import EpisodeBatch, EpisodeStorage, join_batches
from sb3_ctx.drqn import PromptedDRQN
from sb3_ctx.prompting.config import PromptConfig
from sb3_ctx.prompting.prompter import ContextualPrompter
from sb3_ctx.prompting.trajectory import Trajectory
from sb3_ctx.prompting.tree import TrajectoryTree
from tests.test_prompt_options import LoggedValues
from tests.test_time_limit import N_ACTIONS, N_AGENTS, OBS_DIM, mixed_batch
from tests.test_tree import make_traj


def with_prompted(batch: EpisodeBatch, prompted: np.ndarray) -> EpisodeBatch:
    return EpisodeBatch(**{**batch.__dict__, "prompted": prompted})


def random_learner(**kwargs) -> QLearner:
    th.manual_seed(0)
    controller = MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8)
    return QLearner(controller, VDNMixer(), standardise_rewards=False, **kwargs)


# ---- n-step targets -------------------------------------------------------------------------------------


def test_n_step_targets_by_hand():
    rewards = th.tensor([[1.0, 1.0], [2.0, 2.0], [3.0, 0.0]])  # [T, batch]; episode 1 is 2 steps long
    next_values = th.tensor([[10.0, 10.0], [20.0, 20.0], [30.0, 0.0]])
    filled = th.tensor([[True, True], [True, True], [True, False]])
    terminated = th.zeros(3, 2, dtype=th.bool)
    two = n_step_targets(rewards, terminated, next_values, filled, 0.5, 2)
    # y0 = 1 + .5 (2 + .5 * 20) = 7; y1 = 2 + .5 (3 + .5 * 30) = 11; y2 = 3 + .5 * 30 = 18 (the episode ends).
    assert th.allclose(two[:, 0], th.tensor([7.0, 11.0, 18.0]))
    # Episode 1 ends at step 1: y1 bootstraps from its own next value, y0 = 1 + .5 (2 + .5 * 20).
    assert th.allclose(two[:2, 1], th.tensor([7.0, 12.0]))
    terminated[2, 0] = True
    assert th.allclose(
        n_step_targets(rewards, terminated, next_values, filled, 0.5, 2)[:, 0], th.tensor([7.0, 3.5, 3.0])
    )
    one = n_step_targets(rewards, terminated, next_values, filled, 0.5, 1)
    assert th.equal(one, td_targets(rewards, terminated, next_values, 0.5))


def test_the_learner_uses_n_step_targets():
    batch = mixed_batch()
    assert not th.allclose(
        random_learner(n_step=3).compute_td(batch).targets, random_learner().compute_td(batch).targets
    )


@pytest.mark.parametrize("algo", [IQL, VDN, QMIX])
def test_a_plain_learner_takes_n_step_and_keeps_it_through_save_and_load(algo, tmp_path):
    assert algo("spread-3", seed=0, hidden_dim=8).learner.n_step == 1
    model = algo("spread-3", seed=0, hidden_dim=8, n_step=3)
    assert model.learner.n_step == 3
    model.save(tmp_path / "model.zip")
    assert algo.load(tmp_path / "model.zip").learner.n_step == 3
    with pytest.raises(ValueError, match="n_step"):
        algo("spread-3", n_step=0)


def test_a_prompted_run_takes_n_step_from_either_place_but_not_two_values():
    def prompted(**kwargs):
        return QMIX("spread-3", seed=0, hidden_dim=8, prompt="tree", **kwargs).learner.n_step

    assert prompted(n_step=3) == prompted(prompt_config={"n_step": 3}) == 3
    assert prompted(n_step=3, prompt_config={"n_step": 3}) == 3
    with pytest.raises(ValueError, match="n_step=3 and prompt_config.n_step=2 differ"):
        prompted(n_step=3, prompt_config={"n_step": 2})


# ---- TD weight of the predictor's steps ------------------------------------------------------------------


def prompted_flags(batch: EpisodeBatch) -> np.ndarray:
    """The first two steps of every episode are the predictor's, for agent 0 only at step 1."""
    prompted = np.zeros(batch.actions.shape, dtype=bool)
    prompted[:, 0] = True
    prompted[:, 1, 0] = True
    return prompted & batch.filled[..., None]


def test_prefix_out_of_td_gives_zero_weight_to_the_predictors_steps():
    batch = with_prompted(mixed_batch(), prompted_flags(mixed_batch()))
    plain, masked = random_learner().compute_td(batch), random_learner(prefix_in_td=False).compute_td(batch)
    # Time-major [T, batch]: steps 0 and 1 of every episode are out, the rest keep their weight.
    expected = plain.mask.clone()
    expected[:2] = 0.0
    assert th.equal(masked.mask, expected) and th.equal(masked.targets, plain.targets)
    # So whatever happens on those steps does not move the loss.
    changed = with_prompted(batch, batch.prompted)
    changed.rewards[:, :2] += 100.0
    learner = random_learner(prefix_in_td=False)
    assert learner.compute_td(changed).loss()[0].item() == pytest.approx(masked.loss()[0].item())
    assert random_learner().compute_td(changed).loss()[0].item() != pytest.approx(plain.loss()[0].item())


def test_iql_masks_the_predictors_agent_steps_only():
    controller = MultiAgentController(N_AGENTS, OBS_DIM, N_ACTIONS, hidden_dim=8)
    learner = QLearner(controller, None, standardise_rewards=False, prefix_in_td=False)
    batch = with_prompted(mixed_batch(), prompted_flags(mixed_batch()))
    mask = learner.compute_td(batch).mask  # [T, batch, n_agents]
    assert (mask[0] == 0).all() and (mask[1, :, 0] == 0).all() and (mask[1, :, 1] == 1).all()


# ---- DQfD's margin loss ----------------------------------------------------------------------------------


def test_margin_loss_by_hand():
    utilities = th.tensor([[1.0, 3.0, 2.0], [5.0, 0.0, 0.0], [9.0, 9.0, 9.0]])
    actions = th.tensor([0, 0, 1])
    chosen = th.tensor([True, True, False])
    # max(1, 3.8, 2.8) - 1 = 2.8; max(5, 0.8, 0.8) - 5 = 0; the third is not the predictor's.
    assert margin_loss(utilities, actions, chosen, 0.8).item() == pytest.approx(1.4)
    assert margin_loss(utilities, actions, th.zeros(3, dtype=th.bool), 0.8).item() == 0.0


def test_the_margin_loss_enters_the_gradient_step():
    batch = with_prompted(mixed_batch(), prompted_flags(mixed_batch()))
    assert random_learner().compute_td(batch).margin is None
    with_margin, without = random_learner(margin_loss=1.0), random_learner()
    stats = with_margin.train(batch, 0)
    without.train(batch, 0)
    assert stats["margin_loss"] > 0.0 and "margin_loss" not in without.train(batch, 0)
    moved = [a - b for a, b in zip(with_margin.controller.agent.parameters(), without.controller.agent.parameters())]
    assert any(delta.abs().max() > 0 for delta in moved)


# ---- prompted episodes in their own buffer (RLPD) -------------------------------------------------------


PROMPT_FAST = {"warmup_episodes": 2, "predictor_train_interval": 50, "build_trajectories": 8}


def separate_model(**config) -> QMIX:
    return QMIX(
        "spread-3",
        seed=0,
        hidden_dim=8,
        batch_size=8,
        buffer_size=50,
        prompt="pool",
        prompt_config={**PROMPT_FAST, "prompt_data": "separate", **config},
    )


def test_separate_keeps_prompted_episodes_out_of_the_main_buffer(tmp_path):
    model = separate_model()
    model.learn(600)
    own, prior = model.episode_storage, model.prior_storage
    assert len(own) > 0 and len(prior) > 0
    assert not own.prompted[: len(own)].any()
    assert all(prior.prompted[row, : prior.lengths[row]].any() for row in range(len(prior)))
    model.save_replay_buffer(tmp_path / "replay.pkl")
    loaded = separate_model()
    loaded.load_replay_buffer(tmp_path / "replay.pkl")
    assert (len(loaded.episode_storage), len(loaded.prior_storage)) == (len(own), len(prior))
    assert QMIX("spread-3", hidden_dim=8, prompt="pool").prior_storage is None


def test_separate_the_tree_takes_the_prompted_buffers_episodes_and_their_returns_are_logged():
    model = separate_model(rebuild_interval=1000)  # one build: every later episode is an insertion
    inserted: list[Trajectory] = []
    insert = model.prompter.insert
    model.prompter.insert = lambda trajectory: inserted.append(trajectory) or insert(trajectory)
    logged = LoggedValues()
    model.learn(900, callback=logged)
    callback = model.prompt_callback
    prior = model.prior_storage
    assert len(prior) > 0
    # Every stored episode of both buffers was seen, and the prompted ones reached the pool too.
    assert callback._seen_episodes == [model.episode_storage.n_added, prior.n_added]
    prior_rewards = {prior.rewards[row, : prior.lengths[row]].tobytes() for row in range(len(prior))}
    assert sum(trajectory.rewards.tobytes() in prior_rewards for trajectory in inserted) > 0
    prompted_returns = [float(prior.rewards[row, : prior.lengths[row]].sum()) for row in range(len(prior))]
    assert np.mean(callback._returns_by_prompting[True]) == pytest.approx(np.mean(prompted_returns[-100:]))
    assert logged.values["prompt/prompted_return"] == pytest.approx(np.mean(prompted_returns[-100:]), abs=1e-9) or (
        logged.values["prompt/prompted_return"] == pytest.approx(np.mean(prompted_returns[:-1][-100:]))
    )


def prompted_trajectory(rng: np.random.Generator, prompted: bool) -> Trajectory:
    obs = rng.normal(size=(26, 3, 18))
    return Trajectory(
        obs=obs,
        state=obs.reshape(26, -1),
        actions=rng.integers(0, 5, size=(25, 3)),
        rewards=rng.normal(size=25),
        terminated=False,
        prompted=np.full((25, 3), prompted),
    )


@pytest.mark.parametrize("ratio, n_prior", [(0.5, 4), (0.25, 2), (0.0, 0)])
def test_every_batch_mixes_the_buffers_at_the_prior_ratio(ratio, n_prior):
    model = separate_model(prior_ratio=ratio)
    rng = np.random.default_rng(0)
    for prompted in [True] * 3 + [False] * 5:
        trajectory = prompted_trajectory(rng, prompted)
        model._storage_for(trajectory).add(trajectory)
    assert (len(model.episode_storage), len(model.prior_storage)) == (5, 3)
    for _ in range(5):
        batch = model._sample_batch()
        assert len(batch.actions) == 8 and batch.prompted.any(axis=(1, 2)).sum() == n_prior


def test_best_draws_the_prior_ratio_from_the_best_episodes_and_keeps_one_buffer():
    model = separate_model(prompt_data="best", prior_ratio=0.5, build_trajectories=2)
    assert model.prior_storage is None
    rng = np.random.default_rng(0)
    for prompted in [True] * 3 + [False] * 5:
        trajectory = prompted_trajectory(rng, prompted)
        model._storage_for(trajectory).add(trajectory)
    discounts = 0.99 ** np.arange(25)
    best = set(np.sort(model.episode_storage.rewards[:8, :25] @ discounts)[-2:].round(6))
    uniform_part = []
    for _ in range(5):
        batch_returns = (model._sample_batch().rewards[:, :25] @ discounts).round(6)
        assert len(batch_returns) == 8 and all(value in best for value in batch_returns[4:])
        uniform_part.extend(batch_returns[:4])
    assert not all(value in best for value in uniform_part)


def test_prompt_share_zero_never_lets_the_predictor_act():
    model = separate_model(prompt_data="best", prompt_share=0.0)
    model.learn(600)
    assert model.prompter.routes.is_built and not model.prompter.predictor_trained
    assert not model.episode_storage.prompted[: len(model.episode_storage)].any()


def test_prompt_share_zero_still_selects_and_prunes_on_the_predictor_schedule(monkeypatch):
    rng = np.random.default_rng(0)
    trajectories = []
    for _ in range(6):
        obs = rng.normal(size=(7, 2, 4)).astype(np.float32)
        trajectories.append(Trajectory(obs, obs.reshape(7, -1), rng.integers(0, 3, (6, 2)), np.ones(6), False))
    calls: list[str] = []
    prompters = []
    for share in (0.0, 1.0):
        config = PromptConfig(prompt_share=share, n_routes=4, warmup_episodes=0)
        prompter = ContextualPrompter("tree", 2, 4, 3, 6, n_envs=1, config=config, seed=0)
        prompter.build(trajectories, trajectories)
        monkeypatch.setattr(prompter.routes, "prune", lambda: calls.append("prune") or 0)
        monkeypatch.setattr(prompter.predictor, "fit", lambda routes: calls.append("fit") or {})
        prompter.train_predictor()
        prompters.append(prompter)
    assert calls == ["prune", "fit", "prune"]
    assert prompters[0]._rng.random() == prompters[1]._rng.random()  # the same route draws either way


def bounded_tree_model() -> QMIX:
    config = {**PROMPT_FAST, "prompt_share": 0.0, "value_bound": 0.1}
    return QMIX("spread-3", seed=0, hidden_dim=8, batch_size=8, buffer_size=50, prompt="tree", prompt_config=config)


def test_prompt_share_zero_skips_the_fit_and_trains_as_if_it_ran(monkeypatch):
    skipped = bounded_tree_model()
    untrained = {name: value.clone() for name, value in skipped.prompter.predictor.network.state_dict().items()}
    skipped.learn(600)
    fitting = bounded_tree_model()
    train_predictor = ContextualPrompter.train_predictor

    def fit_anyway(prompter: ContextualPrompter) -> dict[str, float]:
        config = prompter.config
        prompter.config = config.replace(prompt_share=1.0)  # the share only gates the fit here
        try:
            return train_predictor(prompter)
        finally:
            prompter.config = config

    monkeypatch.setattr(ContextualPrompter, "train_predictor", fit_anyway)
    fitting.learn(600)
    assert fitting.prompter.predictor_trained and not skipped.prompter.predictor_trained
    for name, value in skipped.prompter.predictor.network.state_dict().items():
        assert th.equal(value, untrained[name])
    assert skipped.prompter.routes.n_nodes == fitting.prompter.routes.n_nodes
    assert skipped.learner.n_updates == fitting.learner.n_updates > 0
    for network in (lambda model: model.controller.agent, lambda model: model.learner.mixer):
        mine, theirs = (network(model).state_dict() for model in (skipped, fitting))
        assert all(th.equal(value, theirs[name]) for name, value in mine.items())


def test_join_batches_pads_to_the_longest():
    storage = EpisodeStorage(4, 4, N_AGENTS, OBS_DIM, N_AGENTS * OBS_DIM)
    for length in (2, 4):
        obs = np.ones((length + 1, N_AGENTS, OBS_DIM))
        storage.add(Trajectory(obs, obs.reshape(length + 1, -1), np.zeros((length, N_AGENTS)), np.ones(length), False))
    joined = join_batches([storage.batch(np.array([0])), storage.batch(np.array([1]))])
    assert joined.actions.shape == (2, 4, N_AGENTS) and joined.obs.shape == (2, 5, N_AGENTS, OBS_DIM)
    np.testing.assert_array_equal(joined.filled.sum(axis=1), [2, 4])


# ---- roll-in (JSRL) --------------------------------------------------------------------------------------


def rollin_prompter(n_envs: int, **config) -> ContextualPrompter:
    prompter = ContextualPrompter("pool", 2, 3, 3, 6, n_envs=n_envs, config=PromptConfig(**config), seed=0)
    prompter.predictor_trained = True
    return prompter


def test_random_rollin_hands_over_at_a_uniform_step():
    prompter = rollin_prompter(200, rollin="random")
    prompter.episode_start()
    handover = prompter._handover.copy()
    assert set(np.unique(handover)) == set(range(7))  # 0 .. T with T = 6
    obs = np.zeros((200, 2, 3), dtype=np.float32)
    for t in range(6):
        # The predictor is in control before h whatever the switch says.
        np.testing.assert_array_equal(prompter.in_control(), t < handover)
        prompter.act(obs)
        prompter.observe(obs + 10.0)  # far from any prediction: the paper's switch would fire at once
    prompter.episode_start()
    stats = prompter.pop_episode_stats()
    assert [episode.relay_step for episode in stats] == np.minimum(handover, 6).tolist()


def test_curriculum_starts_at_t_and_lowers_h_when_the_evaluations_pass_the_threshold():
    prompter = rollin_prompter(2, rollin="curriculum", rollin_threshold=-50.0, rollin_window=2, rollin_decrement=4)
    prompter.episode_start()
    assert (prompter._handover == 6).all()
    for mean_return in (-80.0, -60.0, -40.0):  # moving averages -70, then -50: passes
        prompter.record_evaluation(mean_return)
    assert prompter.rollin.h == 2
    prompter.record_evaluation(-10.0)  # the average starts over: one evaluation is not a window
    assert prompter.rollin.h == 2
    prompter.episode_start()
    assert (prompter._handover == 2).all()
    restored = rollin_prompter(2, rollin="curriculum", rollin_threshold=-50.0, rollin_window=2, rollin_decrement=4)
    restored.load_state_dict(prompter.state_dict())
    assert restored.rollin.h == 2
    with pytest.raises(ValueError, match="rollin_threshold"):
        PromptConfig(rollin="curriculum")


def test_the_switch_rollin_is_the_papers():
    prompter = rollin_prompter(2)
    prompter.episode_start()
    assert prompter._handover is None and prompter.in_control().all()
    prompter.switch.in_control[0] = False
    np.testing.assert_array_equal(prompter.in_control(), [False, True])


# ---- options: defaults, CLI, refusals ---------------------------------------------------------------------


def test_the_paper_preset_keeps_every_mechanism_off():
    config = PromptConfig.from_dict({"preset": "paper"})
    assert (config.prompt_data, config.margin_loss, config.n_step, config.rollin, config.prefix_in_td) == (
        "replay",
        0.0,
        1,
        "switch",
        True,
    )


def test_the_cli_params_reach_the_prompt_config():
    params = parse_params(
        ["prompt_config.prompt_data:separate", "prompt_config.margin_loss:0.5", "prompt_config.prefix_in_td:false"]
    )
    hyperparameters, _ = run_hyperparameters("qmix", "spread-3", "tree", default_conf_path("qmix"), params)
    config = PromptConfig.from_dict(hyperparameters["prompt_config"])
    assert (config.prompt_data, config.margin_loss, config.prefix_in_td) == ("separate", 0.5, False)
    with pytest.raises(ValueError, match="prompt_data"):
        PromptConfig(prompt_data="mixed")


def test_prompted_drqn_refuses_what_only_the_multi_agent_learners_do():
    with pytest.raises(ValueError, match="margin_loss"):
        PromptedDRQN("spread-1", prompt="pool", prompt_config={"margin_loss": 1.0})


# ---- value lower bound (EMC) -----------------------------------------------------------------------------


def test_the_tree_holds_the_best_return_to_go_of_each_node():
    states = np.arange(4, dtype=np.float32)[:, None]
    low, high = make_traj(states, [[0], [1], [0]], [0.0, 1.0, 0.0]), make_traj(states, [[0], [1], [0]], [2.0, 0.0, 3.0])
    tree = TrajectoryTree(PromptConfig(gamma=0.5), seed=0)
    tree.build([low], [low, high])
    tree.insert(high)
    # Same states and actions: one path. Returns-to-go: low [0.5, 1, 0], high [2.75, 1.5, 3].
    np.testing.assert_allclose(tree.best_returns(low), [2.75, 1.5, 3.0])
    assert tree.match(low)[0].best_return == pytest.approx(2.75)
    elsewhere = make_traj(states + 100.0, [[0], [1], [0]], [0.0, 0.0, 0.0])
    assert np.isnan(tree.best_returns(elsewhere)).all()


def test_standardised_returns_follow_the_reward_scaling():
    filled = np.ones((1, 3), dtype=bool)
    returns = np.array([[1.0 + 0.5 * 2.0 + 0.25 * 3.0, 2.0 + 0.5 * 3.0, 3.0]])
    # Standardised rewards (r - 1) / 2 = [0, 0.5, 1].
    expected = [[0.0 + 0.5 * 0.5 + 0.25 * 1.0, 0.5 + 0.5 * 1.0, 1.0]]
    np.testing.assert_allclose(standardised_returns(returns, filled, 1.0, 2.0, 0.5), expected)


def test_the_value_bound_pushes_q_tot_up_to_the_bound_only():
    batch = mixed_batch()
    learner = random_learner(value_bound=1.0)
    with th.no_grad():
        chosen = learner.compute_td(batch).chosen.numpy().T  # [batch, T]
    bounds = np.full(batch.filled.shape, np.nan)
    bounds[0, 0] = chosen[0, 0] + 2.0  # below the bound by 2
    bounds[1, 0] = chosen[1, 0] - 5.0  # above it: no loss
    terms = learner.compute_td(batch, bounds)
    assert terms.bound.item() == pytest.approx(4.0 / 2, rel=1e-5)  # (2^2 + 0) over the 2 bounded steps
    assert random_learner().compute_td(batch, bounds).bound is None
    stats = learner.train(batch, 0, bounds)
    assert stats["value_bound_loss"] == pytest.approx(2.0, rel=1e-4)


def test_the_value_bound_needs_the_tree():
    with pytest.raises(ValueError, match="needs prompt='tree'"):
        QMIX("spread-3", hidden_dim=8, prompt="pool", prompt_config={"value_bound": 1.0})


def test_a_value_bound_discounted_unlike_the_learner_is_warned_about():
    with pytest.warns(UserWarning, match=r"prompt_config.gamma=0.99, the learner with gamma=0.95"):
        QMIX("spread-3", hidden_dim=8, gamma=0.95, prompt="tree", prompt_config={"value_bound": 1.0})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        QMIX("spread-3", hidden_dim=8, gamma=0.95, prompt="tree", prompt_config={"value_bound": 1.0, "gamma": 0.95})


def test_greedy_evaluations_reach_the_curriculum():
    config = {**PROMPT_FAST, "rollin": "curriculum", "rollin_threshold": -1e9, "rollin_window": 1}
    model = QMIX("spread-3", seed=0, hidden_dim=8, batch_size=4, buffer_size=50, prompt="pool", prompt_config=config)
    # Every evaluation passes so low a threshold, so each of the 3 lowers h by rollin_decrement (5).
    model.learn(150, callback=MultiAgentEvalCallback(n_eval_episodes=2, eval_freq=50))
    assert model.prompter.rollin.h == 25 - 3 * 5
