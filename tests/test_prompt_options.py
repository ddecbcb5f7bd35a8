"""The prompting options beyond the paper (ours): presets, prompt share, exploration style, advantage ranking."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

from marl import QMIX
from marl.controller import MultiAgentController
from marl.experiment import parse_params
from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.drqn import PromptedDRQN
from sb3_ctx.prompting.bridge import start_advantages, top_trajectories
from sb3_ctx.prompting.config import DEFAULT_PRESET, PRESETS, PromptConfig
from sb3_ctx.prompting.prompter import ContextualPrompter
from sb3_ctx.prompting.styles import prompt_style
from sb3_ctx.prompting.switch import SwitchCalibration, cosine_distance
from sb3_ctx.prompting.trajectory import Trajectory

# ---- presets ----------------------------------------------------------------------------------------


def test_paper_preset_is_the_dataclass_defaults():
    assert PromptConfig.from_dict({"preset": "paper"}) == PromptConfig()
    assert PromptConfig().preset == "paper"


def test_default_preset_fills_what_the_mapping_leaves_out():
    config = PromptConfig.from_dict({"sample_width": 20})
    expected = PromptConfig(**{**PRESETS[DEFAULT_PRESET], "sample_width": 20, "preset": DEFAULT_PRESET})
    assert config == expected


def test_explicit_fields_win_over_the_preset():
    config = PromptConfig.from_dict({"preset": "ours", "prompt_share": 0.3})
    assert config.prompt_share == 0.3 and config.preset == "ours"


def test_unknown_preset_names_the_valid_ones():
    with pytest.raises(ValueError, match="preset 'fast'.*paper, ours"):
        PromptConfig.from_dict({"preset": "fast"})


def test_round_trip_and_configs_saved_before_presets_read_as_paper():
    ours = PromptConfig.from_dict({"preset": "ours"})
    assert PromptConfig.from_dict(ours.to_dict()) == ours
    saved = PromptConfig().to_dict()
    for name in ("preset", "prompt_share", "prompt_style", "route_ranking"):
        del saved[name]
    assert PromptConfig.from_saved(saved) == PromptConfig()


def test_cli_params_select_a_preset():
    assert parse_params(["prompt_config.preset:paper"]) == {"prompt_config": {"preset": "paper"}}


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [("prompt_share", -0.1, "prompt_share"), ("prompt_share", 1.5, "prompt_share"), ("prompt_style", "x", "prefix")],
)
def test_bad_option_values_are_named(field, value, message):
    with pytest.raises(ValueError, match=message):
        PromptConfig(**{field: value})


# ---- prompt share -----------------------------------------------------------------------------------


def active_prompter(n_envs: int, **config) -> ContextualPrompter:
    prompter = ContextualPrompter("pool", 2, 3, 4, 5, n_envs=n_envs, config=PromptConfig(**config), seed=0)
    prompter.predictor_trained = True
    return prompter


@pytest.mark.parametrize("share", [1.0, 0.5, 0.2])
def test_prompt_share_is_the_share_of_prompted_episodes(share: float):
    prompter = active_prompter(n_envs=1000, prompt_share=share)
    prompter.episode_start()
    assert prompter.in_control().mean() == pytest.approx(share, abs=0.05)


def test_prompt_share_draws_nothing_from_the_route_stream():
    shared, full = active_prompter(8, prompt_share=0.5), active_prompter(8)
    shared.episode_start()
    full.episode_start()
    assert shared._rng.random() == full._rng.random()


def test_collaborative_controller_is_the_paper_prefix_for_every_episode():
    evaluation = active_prompter(4, prompt_share=0.1, prompt_style="explore").for_evaluation(4)
    evaluation.episode_start()
    assert evaluation.in_control().all() and evaluation.prompt_style == "prefix"


# ---- exploration style ------------------------------------------------------------------------------


def test_exploring_agents_take_the_guide_action_and_greedy_ones_do_not():
    controller = MultiAgentController(3, 4, 5)
    q = np.zeros((400, 3, 5))
    q[..., 4] = 1.0
    guide = np.full((400, 3), 1)
    guide[:200] = -1  # no guide there: uniform exploration
    plain = controller.select_actions(q, 0.5, np.random.default_rng(0))
    guided = controller.select_actions(q, 0.5, np.random.default_rng(0), exploration_actions=guide)
    explored = plain[200:] != 4
    assert set(np.unique(guided[200:])) == {1, 4}
    np.testing.assert_array_equal(guided[:200], plain[:200])  # the same random numbers either way
    assert (guided[200:][explored] == 1).all()
    assert (controller.select_actions(q, 0.0, np.random.default_rng(0), exploration_actions=guide) == 4).all()


def test_greedy_style_replaces_the_greedy_action_and_keeps_exploring():
    controller = MultiAgentController(3, 4, 5)
    q = np.zeros((400, 3, 5))
    q[..., 4] = 1.0
    guide = np.full((400, 3), 1)
    guide[:200] = -1
    assert (controller.select_actions(q, 0.0, np.random.default_rng(0), greedy_actions=guide)[200:] == 1).all()
    plain = controller.select_actions(q, 0.5, np.random.default_rng(0))
    guided = controller.select_actions(q, 0.5, np.random.default_rng(0), greedy_actions=guide)
    np.testing.assert_array_equal(guided[:200], plain[:200])
    explored = np.random.default_rng(0).random((2, 400, 3))[0][200:] < 0.5  # the controller's coin draws
    np.testing.assert_array_equal(guided[200:][explored], plain[200:][explored])
    assert (guided[200:][~explored] == 1).all()


def test_prompted_drqn_explore_style_keeps_greedy_actions():
    model = PromptedDRQN("spread-1", prompt="pool", prompt_config={"prompt_style": "explore"}, seed=0)
    greedy = np.array([3] * 500)
    np.random.seed(0)
    explored, guided = model._explore(greedy, 0.3, exploration_actions=np.full(500, 1))
    np.testing.assert_array_equal(guided, explored == 1)
    assert set(np.unique(explored)) == {1, 3}
    assert (explored == 1).mean() == pytest.approx(0.3, abs=0.07)


# ---- advantage ranking ------------------------------------------------------------------------------


def two_start_storage() -> EpisodeStorage:
    """Start A (state 0) is lucky: every return near 10; start B (state 5): returns near 0, one of 4."""
    storage = EpisodeStorage(capacity=40, max_length=2, n_agents=1, obs_dim=1, state_dim=1)
    rng = np.random.default_rng(0)
    for episode in range(40):
        lucky = episode < 20
        start = 0.0 if lucky else 5.0
        value = 10.0 + rng.normal(0, 0.1) if lucky else (4.0 if episode == 30 else rng.normal(0, 0.1))
        obs = np.full((3, 1, 1), start, dtype=np.float32)
        rewards = np.array([value, 0.0], dtype=np.float32)
        storage.add(Trajectory(obs, obs[:, 0], np.zeros((2, 1), dtype=np.int64), rewards, terminated=False))
    return storage


def test_advantage_is_the_return_against_its_start_cluster():
    storage = two_start_storage()
    advantages = start_advantages(storage, gamma=1.0, n_clusters=2, seed=0)
    assert advantages.argmax() == 30
    assert abs(advantages[:20].mean()) < 1e-9 and abs(advantages[20:].mean()) < 1e-9


def test_return_ranking_takes_lucky_starts_and_advantage_ranking_does_not():
    storage = two_start_storage()
    by_return = top_trajectories(storage, 1, gamma=1.0)
    by_advantage = top_trajectories(storage, 1, gamma=1.0, ranking="advantage", n_clusters=2, seed=0)
    assert by_return[0].obs[0, 0, 0] == 0.0
    assert by_advantage[0].obs[0, 0, 0] == 5.0 and by_advantage[0].rewards[0] == 4.0
    with pytest.raises(ValueError, match="ranking must be one of"):
        top_trajectories(storage, 1, gamma=1.0, ranking="luck")


# ---- diagnostics ------------------------------------------------------------------------------------


class LoggedValues(BaseCallback):
    """Keeps the last value of each prompt/ figure the learner logged."""

    def __init__(self) -> None:
        super().__init__()
        self.values: dict[str, float] = {}

    def _on_step(self) -> bool:
        self.values.update({k: v for k, v in self.logger.name_to_value.items() if k.startswith("prompt/")})
        return True


def test_prompted_and_epsilon_greedy_episode_returns_are_logged_apart():
    config = {"warmup_episodes": 4, "predictor_train_interval": 100, "prompt_share": 0.5, "n_routes": 4}
    model = QMIX("spread-3", prompt="pool", prompt_config=config, seed=0, batch_size=4, hidden_dim=8)
    logged = LoggedValues()
    model.learn(1500, callback=logged)
    storage = model.episode_storage
    size = len(storage)
    returns = storage.rewards[:size].astype(np.float64).sum(axis=1)
    prompted = storage.prompted[:size].any(axis=(1, 2))
    assert 0 < prompted.sum() < size
    # The figures are the stored episodes' own, split by whether the predictor chose an action in them (the last
    # episode is picked up on the step after it is stored, so it may not be in yet).
    for name, rows in (("prompt/prompted_return", prompted), ("prompt/unprompted_return", ~prompted)):
        means = [returns[: size - late][rows[: size - late]][-100:].mean() for late in (0, 1)]
        assert min(abs(logged.values[name] - mean) for mean in means) < 1e-4


# ---- calibrated switch ------------------------------------------------------------------------------


def calibrated_prompter(quantile: float = 0.9) -> tuple[ContextualPrompter, dict[str, float], list[Trajectory]]:
    rng = np.random.default_rng(0)
    config = PromptConfig(
        n_routes=8, predictor_epochs=20, warmup_episodes=0, switch_distance="calibrated", switch_quantile=quantile
    )
    prompter = ContextualPrompter("pool", 2, 4, 3, 6, n_envs=1, config=config, seed=0)
    trajectories = []
    for _ in range(12):
        obs = np.cumsum(rng.normal(0, 0.01, (7, 2, 4)), axis=0).astype(np.float32) + 1.0
        trajectories.append(Trajectory(obs, obs.reshape(7, -1), rng.integers(0, 3, (6, 2)), np.ones(6), False))
    prompter.build(trajectories, trajectories)
    metrics = prompter.train_predictor()
    return prompter, metrics, trajectories


def test_teacher_forced_errors_match_what_the_predictor_expects_when_acting():
    prompter, _, _ = calibrated_prompter()
    route = prompter.routes.select_routes(1)[0]
    predicted_change, real_change = prompter.predictor.prediction_errors([route])
    assert predicted_change.shape == real_change.shape == (route.length, 2, 4)
    hidden = prompter.predictor.initial_hidden(1)
    for t in range(route.length):
        _, next_obs, hidden = prompter.predictor.act(route.obs[t][None], hidden)
        np.testing.assert_allclose(next_obs[0] - route.obs[t], predicted_change[t], atol=1e-5)
    np.testing.assert_allclose(real_change, route.next_obs - route.obs, atol=1e-6)


def test_calibrated_threshold_is_the_quantile_of_the_scaled_held_out_errors():
    prompter, metrics, _ = calibrated_prompter(quantile=0.75)
    routes = prompter.routes.select_routes(4)
    threshold = prompter.switch.metric.calibrate(prompter.predictor, routes)["switch_threshold"]
    predicted, real = prompter.predictor.prediction_errors(routes)
    scale = np.sqrt((real.astype(np.float64) ** 2).mean(axis=(0, 1))) + 1e-3
    errors = np.sqrt((((predicted - real) / scale) ** 2).mean(axis=-1)).max(axis=-1)
    assert threshold == pytest.approx(np.quantile(errors, 0.75))
    assert prompter.switch.calibration.threshold == threshold and "switch_threshold" in metrics


def test_calibrated_switch_sees_a_small_mismatch_that_cosine_misses():
    prompter, _, _ = calibrated_prompter()
    prompter.switch.calibration = SwitchCalibration(np.full(4, 0.01), threshold=2.0)
    real = np.ones((1, 2, 4))
    predicted = real.copy()
    predicted[0, 0, 0] += 0.1  # ten steps' worth of that feature's motion, a 0.1 % change of the vector
    assert cosine_distance(predicted, real)[0] < 0.01  # the paper's cosine keeps the predictor
    prompter.switch.reset()
    assert not prompter.switch.update(predicted, real)[0]
    prompter.switch.reset()
    assert prompter.switch.update(real + 0.005, real)[0]  # half a step's motion: within tolerance


def test_calibration_travels_with_the_prompter_state_and_to_evaluation():
    prompter, _, _ = calibrated_prompter()
    restored = ContextualPrompter("pool", 2, 4, 3, 6, n_envs=1, config=prompter.config, seed=1)
    restored.load_state_dict(prompter.state_dict())
    np.testing.assert_array_equal(restored.switch.calibration.feature_scale, prompter.switch.calibration.feature_scale)
    assert prompter.for_evaluation(3).switch.calibration is prompter.switch.calibration
    with pytest.raises(ValueError, match="positive scales"):
        SwitchCalibration(np.zeros(4), 1.0)


@pytest.mark.parametrize(("style", "hook"), [("explore", "exploration_actions"), ("greedy", "greedy_actions")])
def test_guide_styles_fill_their_hook_and_mark_envs_out_of_control(style, hook):
    prompter = active_prompter(4, prompt_style=style)
    prompter.episode_start()
    prompter.switch.in_control[[1, 3]] = False
    seen = {}

    def select(**hooks):
        seen.update(hooks)
        return np.zeros((4, 2), dtype=np.int64), hooks[hook] >= 0

    _, chosen = prompt_style(style).choose(prompter, np.zeros((4, 2, 3), dtype=np.float32), select)
    assert list(seen) == [hook] and seen[hook].shape == (4, 2)
    assert (seen[hook][[1, 3]] == -1).all() and (seen[hook][[0, 2]] >= 0).all()
    assert not chosen[[1, 3]].any()
    with pytest.raises(ValueError, match="prefix"):
        prompt_style("suffix")
