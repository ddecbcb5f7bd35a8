"""The shared argument checks: what passes, and the one-line error for what does not."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from sb3_ctx.common.checks import check_float, check_int, check_settings


@pytest.mark.parametrize("value", [0, 3, 10**12])
def test_check_int_takes_python_integers_at_least_the_minimum(value):
    check_int("n", value, 0)


@pytest.mark.parametrize("value", [-1, 2.0, True, np.int64(3), "3", None])
def test_check_int_names_the_argument_and_the_value(value):
    with pytest.raises(ValueError, match=f"^n must be an integer >= 0, got {re.escape(repr(value))}$"):
        check_int("n", value, 0)


def test_check_int_none_when_allowed():
    check_int("seed", None, 0, allow_none=True)
    with pytest.raises(ValueError, match="seed must be an integer >= 0 or None, got -2"):
        check_int("seed", -2, 0, allow_none=True)


@pytest.mark.parametrize("value", [0.5, 1, np.float64(0.25), 1.0])
def test_check_float_takes_finite_numbers_in_range(value):
    check_float("gamma", value, 0.0, 1.0)


@pytest.mark.parametrize(
    ("value", "bound"),
    [(0.0, "> 0.0"), (math.inf, "> 0.0"), (math.nan, "> 0.0"), (False, "> 0.0"), ("1", "> 0.0")],
)
def test_check_float_open_bound_without_upper_limit(value, bound):
    with pytest.raises(ValueError, match=rf"^lr must be a finite number {bound}, got"):
        check_float("lr", value, 0.0, low_open=True)


def test_check_float_names_both_bounds():
    with pytest.raises(ValueError, match=r"^gamma must be a finite number >= 0.0 and <= 1.0, got 1.5$"):
        check_float("gamma", 1.5, 0.0, 1.0)


@pytest.mark.parametrize("value", [None, {}, {"episode_limit": 50}])
def test_check_settings_takes_none_or_a_mapping_of_names(value):
    check_settings("env_kwargs", value)


@pytest.mark.parametrize("value", [0, "", ["episode_limit"], {1: 50}])
def test_check_settings_names_the_argument_and_the_value(value):
    with pytest.raises(
        ValueError,
        match=f"^env_kwargs must be None or a mapping of setting names to values, got {re.escape(repr(value))}$",
    ):
        check_settings("env_kwargs", value)
