"""The switch function: Eq. 12 thresholds, its distances (cosine, calibrated) and the per-episode relay."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_ctx.prompting.config import SWITCH_DISTANCES, PromptConfig
from sb3_ctx.prompting.switch import (
    SWITCH_DISTANCE_CLASSES,
    CalibratedDistance,
    CosineDistance,
    SwitchCalibration,
    SwitchFunction,
    cosine_distance,
    scaled_error,
    switch_distance,
)

# d_start = 0.1, d_end = 0.5, T = 20: d_delta = (0.5 - 0.1) / 20 = 0.02.
SCHEDULE = PromptConfig(switch_threshold=None, switch_d_start=0.1, switch_d_end=0.5)


def obs(*agents: list[float]) -> np.ndarray:
    """One env's observations ``[1, n_agents, obs_dim]``."""
    return np.array([agents], dtype=np.float64)


def test_schedule_thresholds_by_hand():
    switch = SwitchFunction(SCHEDULE, episode_limit=20)
    # t = 0: 1 - e^{-0.5} = 1 - 0.6065306597 = 0.3934693403
    assert switch.threshold(0) == pytest.approx(0.3934693403)
    # t = T/2 = 10: 1 - e^{-(0.5 - 0.02 * 10)} = 1 - e^{-0.3} = 1 - 0.7408182207 = 0.2591817793
    assert switch.threshold(10) == pytest.approx(0.2591817793)
    # t = T = 20: 1 - e^{-(0.5 - 0.4)} = 1 - e^{-0.1} = 1 - 0.9048374180 = 0.0951625820
    assert switch.threshold(20) == pytest.approx(0.0951625820)
    # Past the episode limit the threshold stays at its t = T value instead of going negative.
    assert switch.threshold(35) == pytest.approx(0.0951625820)
    np.testing.assert_allclose(switch.threshold(np.array([0, 10, 20])), [0.3934693403, 0.2591817793, 0.0951625820])
    assert isinstance(switch.threshold(3), float)


def test_constant_threshold():
    switch = SwitchFunction(PromptConfig(switch_threshold=0.1), episode_limit=25)
    assert switch.threshold(0) == 0.1
    assert switch.threshold(25) == 0.1
    np.testing.assert_array_equal(switch.threshold(np.arange(3)), [0.1, 0.1, 0.1])


def test_threshold_rejects_negative_or_fractional_steps():
    switch = SwitchFunction()
    with pytest.raises(ValueError, match="t >= 0"):
        switch.threshold(-1)
    with pytest.raises(ValueError, match="integer"):
        switch.threshold(1.5)


@pytest.mark.parametrize(
    ("predicted", "real", "expected"),
    [
        ([1.0, 0.0], [1.0, 0.0], 0.0),  # same direction
        ([2.0, 0.0], [5.0, 0.0], 0.0),  # lengths do not matter
        ([1.0, 0.0], [0.0, 1.0], 1.0),  # orthogonal: cos = 0
        ([1.0, 0.0], [-1.0, 0.0], 2.0),  # opposite: cos = -1
        ([3.0, 4.0], [4.0, 3.0], 0.04),  # cos = (12 + 12) / (5 * 5) = 0.96
        ([1.0, 1.0], [1.0, 0.0], 0.2928932188),  # cos = 1 / sqrt(2) = 0.7071067812
        ([0.0, 0.0], [0.0, 0.0], 0.0),  # both zero: nothing to mis-predict
        ([0.0, 0.0], [1.0, 0.0], 1.0),  # one zero: as far as orthogonal
        ([1.0, 0.0], [0.0, 0.0], 1.0),
    ],
)
def test_cosine_distance_by_hand(predicted, real, expected):
    assert cosine_distance(obs(predicted), obs(real))[0] == pytest.approx(expected)


def test_distance_is_the_largest_over_agents_per_env():
    # env 0: agents at distances 0, 0.04, 1 -> 1; env 1: agents at 0, 0, 0.04 -> 0.04.
    predicted = np.array([[[1, 0], [3, 4], [1, 0]], [[1, 0], [0, 2], [3, 4]]], dtype=np.float32)
    real = np.array([[[1, 0], [4, 3], [0, 1]], [[3, 0], [0, 1], [4, 3]]], dtype=np.float32)
    np.testing.assert_allclose(cosine_distance(predicted, real), [1.0, 0.04], atol=1e-7)


def test_mean_reduction_averages_the_agents_and_keeps_control_through_one_mismatch():
    predicted = np.array([[[1, 0], [3, 4], [1, 0]]], dtype=np.float32)
    real = np.array([[[1, 0], [4, 3], [0, 1]]], dtype=np.float32)  # agent distances 0, 0.04, 1
    np.testing.assert_allclose(cosine_distance(predicted, real, "mean"), [1.04 / 3], atol=1e-7)
    for reduction, in_control in (("max", False), ("mean", True)):
        switch = SwitchFunction(PromptConfig(switch_threshold=0.4, switch_agent_reduction=reduction), n_envs=1)
        np.testing.assert_array_equal(switch.update(predicted, real), [in_control])
    with pytest.raises(ValueError, match=r"reduction must be one of \['max', 'mean'\]"):
        cosine_distance(predicted, real, "median")
    with pytest.raises(ValueError, match=r"scaled_error reduction must be one of \['max', 'mean'\]"):
        scaled_error(predicted, real, np.ones(2), "maxx")
    with pytest.raises(ValueError, match="switch_agent_reduction"):
        PromptConfig(switch_agent_reduction="median")


def test_distance_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="same shape"):
        cosine_distance(np.zeros((1, 2, 3)), np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match="n_envs, n_agents, obs_dim"):
        cosine_distance(np.zeros((2, 3)), np.zeros((2, 3)))


def test_predictor_keeps_control_while_predictions_match_and_never_takes_it_back():
    switch = SwitchFunction(PromptConfig(switch_threshold=0.1), episode_limit=25)
    match, miss = obs([3.0, 4.0]), obs([4.0, -3.0])  # distances 0 and 1 from [3, 4]
    assert switch.in_control.tolist() == [True]
    for step in range(3):
        # A distance of exactly 0 is <= a threshold, even one of 0 (checked below).
        assert switch.update(match, obs([3.0, 4.0])).tolist() == [True]
        assert switch.steps.tolist() == [step + 1]
        assert switch.relay_step.tolist() == [-1]
    assert switch.prompted_steps.tolist() == [3]
    # The fourth step (t = 3) is mis-predicted: the utility network acts from step 4 on.
    assert switch.update(miss, obs([3.0, 4.0])).tolist() == [False]
    assert switch.relay_step.tolist() == [4]
    assert switch.last_distance == pytest.approx([1.0])
    for _ in range(5):
        assert switch.update(match, obs([3.0, 4.0])).tolist() == [False]
    assert switch.relay_step.tolist() == [4]
    assert switch.steps.tolist() == [9]
    assert switch.prompted_steps.tolist() == [4]
    switch.reset()
    assert switch.in_control.tolist() == [True]
    assert switch.relay_step.tolist() == [-1]
    assert switch.steps.tolist() == [0]


def test_distance_equal_to_a_zero_threshold_keeps_control():
    switch = SwitchFunction(PromptConfig(switch_threshold=0.0))
    assert switch.update(obs([0.0, 2.0]), obs([0.0, 5.0])).tolist() == [True]


def test_update_compares_with_the_threshold_of_the_next_step():
    # T = 20 schedule: d_1 = 1 - e^{-(0.5 - 0.02)} = 0.3812166, d_2 = 1 - e^{-0.46} = 0.3687164.
    # Real [5, sqrt(39)] has norm 8, so against [1, 0]: cos = 5 / 8, distance 0.375, between d_2 and d_1.
    switch = SwitchFunction(SCHEDULE, episode_limit=20)
    predicted, real = obs([1.0, 0.0]), obs([5.0, np.sqrt(39.0)])
    assert switch.update(predicted, real).tolist() == [True]  # t = 0 judged with d_1: 0.375 <= 0.3812
    assert switch.update(predicted, real).tolist() == [False]  # t = 1 judged with d_2: 0.375 > 0.3687
    assert switch.relay_step.tolist() == [2]


def test_envs_relay_independently_and_reset_by_mask():
    switch = SwitchFunction(PromptConfig(switch_threshold=0.1), n_envs=3)
    predicted = np.array([[[1.0, 0.0]], [[1.0, 0.0]], [[1.0, 0.0]]])
    real_all_match = predicted.copy()
    real_env1_miss = np.array([[[1.0, 0.0]], [[0.0, 1.0]], [[1.0, 0.0]]])
    assert switch.update(predicted, real_all_match).tolist() == [True, True, True]
    assert switch.update(predicted, real_env1_miss).tolist() == [True, False, True]
    assert switch.relay_step.tolist() == [-1, 2, -1]
    np.testing.assert_allclose(switch.last_distance, [0.0, 1.0, 0.0])
    assert switch.update(predicted, real_all_match).tolist() == [True, False, True]
    assert switch.prompted_steps.tolist() == [3, 2, 3]
    # Env 1's episode ends and restarts; env 0 and env 2 play on.
    switch.reset(np.array([False, True, False]))
    assert switch.in_control.tolist() == [True, True, True]
    assert switch.steps.tolist() == [3, 0, 3]
    assert switch.relay_step.tolist() == [-1, -1, -1]
    real_env0_miss = np.array([[[-1.0, 0.0]], [[1.0, 0.0]], [[1.0, 0.0]]])
    assert switch.update(predicted, real_env0_miss).tolist() == [False, True, True]
    assert switch.relay_step.tolist() == [4, -1, -1]
    assert switch.steps.tolist() == [4, 1, 4]


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="n_envs"):
        SwitchFunction(n_envs=0)
    with pytest.raises(ValueError, match="episode_limit"):
        SwitchFunction(episode_limit=0)
    switch = SwitchFunction(n_envs=2)
    with pytest.raises(ValueError, match="n_envs=2"):
        switch.update(np.zeros((3, 1, 2)), np.zeros((3, 1, 2)))
    with pytest.raises(ValueError, match="same shape"):
        switch.update(np.zeros((2, 1, 2)), np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match=r"booleans of shape \(2,\)"):
        switch.reset(np.array([True]))
    with pytest.raises(ValueError, match="booleans"):
        switch.reset(np.array([1, 0]))


# ---- distances ----------------------------------------------------------------------------------


class ScriptedPredictor:
    """Teacher-forced changes that miss the real ones by a known amount on feature 0."""

    def prediction_errors(self, routes):
        real = np.tile(np.array([0.3, 0.0, 0.4]), (len(routes), 2, 1))
        predicted = real.copy()
        predicted[:, 0, 0] += np.arange(len(routes))
        return predicted, real


def test_each_distance_is_made_by_its_name_and_an_unknown_one_names_the_valid_ones():
    assert tuple(SWITCH_DISTANCE_CLASSES) == SWITCH_DISTANCES
    assert type(switch_distance(PromptConfig())) is CosineDistance
    assert type(SwitchFunction(PromptConfig(switch_distance="calibrated")).metric) is CalibratedDistance
    config = PromptConfig()
    config.switch_distance = "euclidean"  # past PromptConfig's own check
    with pytest.raises(ValueError, match=r"valid distances are \['cosine', 'calibrated'\]"):
        switch_distance(config)


def test_cosine_trains_on_every_route_and_keeps_no_state():
    metric = CosineDistance(PromptConfig())
    routes = list(range(8))
    assert metric.split_routes(routes) == (routes, [])
    assert metric.calibrate(ScriptedPredictor(), routes) == {}
    assert metric.calibration is None and metric.state_dict() is None


def test_calibrated_holds_a_quarter_out_and_tolerates_the_quantile_of_the_scaled_errors():
    metric = CalibratedDistance(PromptConfig(switch_distance="calibrated", switch_quantile=0.5))
    assert metric.split_routes(list(range(8))) == ([0, 1, 2, 3, 4, 5], [6, 7])
    assert metric.split_routes(list(range(3))) == ([0, 1], [2])
    assert metric.split_routes([0]) == ([0], [0])  # a single route serves both
    # RMS change per feature: 0.3, 0, 0.4 (+ the floor); route r misses feature 0 of agent 0 by r.
    metrics = metric.calibrate(ScriptedPredictor(), [0, 1, 2])
    scale = np.array([0.3, 0.0, 0.4]) + 1e-3
    np.testing.assert_allclose(metric.calibration.feature_scale, scale)
    errors = [r / scale[0] / np.sqrt(3) for r in range(3)]  # the max agent: sqrt(((r / s0)^2 + 0 + 0) / 3)
    assert metrics == {"switch_threshold": pytest.approx(np.median(errors))}
    restored = CalibratedDistance(metric.config)
    restored.load_state_dict(metric.state_dict())
    np.testing.assert_array_equal(restored.calibration.feature_scale, metric.calibration.feature_scale)
    assert restored.calibration.threshold == metric.calibration.threshold
    restored.load_state_dict(None)  # a state saved before any calibration keeps the current one
    assert restored.calibration is not None


def test_calibrated_measures_as_cosine_until_calibrated_then_against_its_own_threshold():
    config = PromptConfig(switch_distance="calibrated", switch_threshold=0.1)
    real = np.ones((1, 2, 3))
    predicted = real + np.array([0.05, 0.0, 0.0])  # cosine distance ~2e-4: within 0.1
    switch = SwitchFunction(config, n_envs=1)
    assert switch.update(predicted, real)[0]
    switch.reset()
    switch.calibration = SwitchCalibration(np.full(3, 0.01), threshold=2.0)  # 0.05 is 5 / sqrt(3) scaled units
    assert not switch.update(predicted, real)[0]
    assert switch.last_distance[0] == pytest.approx(5 / np.sqrt(3))
