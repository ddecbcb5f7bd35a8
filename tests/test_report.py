"""Tests of the report's arithmetic and formatting (``marl report``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from marl.bench.aggregate import (
    RANDOM_FILE,
    SeedCurve,
    first_step_reaching,
    mean_std,
    random_baselines,
    speedup,
    threshold_return,
    values_at,
)
from marl.bench.report_tables import bold_best, format_steps
from marl.plotting import RunCurve
from marl.run_folder import RunConfig

# ---- report arithmetic -----------------------------------------------------------------------------------


def test_threshold_is_ninety_percent_of_the_way_from_random_to_plain():
    assert threshold_return(-100.0, -50.0) == pytest.approx(-55.0)  # -100 + 0.9 * 50
    assert threshold_return(-79.0, -120.0) is None  # the plain learner is worse than random
    assert threshold_return(0.9, 1.0, plain_spread=0.7) is None  # better than random only by noise
    assert threshold_return(0.9, 2.0, plain_spread=0.7) == pytest.approx(1.89)


def test_steps_to_threshold_and_speedup():
    curve = SeedCurve(np.array([1000.0, 2000, 3000, 4000]), np.array([-90.0, -60, -54, -50]), np.zeros(4), 3)
    assert first_step_reaching(curve, -55.0) == 3000
    assert first_step_reaching(curve, -49.0) is None
    assert speedup(3000, 1000) == 3.0
    assert speedup(3000, None) is None


def test_values_at_takes_each_runs_latest_point_by_then():
    config = RunConfig("qmix", "spread-3", "none", 0, 10, 1, 1, 1, "cpu")
    a = RunCurve(Path("a"), config, np.array([500.0, 1000.0]), np.array([-3.0, -1.0]))
    b = RunCurve(Path("b"), config, np.array([1000.0]), np.array([-2.0]))
    assert values_at([a, b], 1000).tolist() == [-1.0, -2.0]
    assert values_at([a, b], 700).tolist() == [-3.0]
    assert mean_std(values_at([a, b], 1000)) == (-1.5, 0.5)
    # A run still going (--partial) has no value at steps more than an evaluation interval past its last point.
    assert values_at([a, b], 1400).tolist() == [-1.0, -2.0]
    assert values_at([a, b], 1500).tolist() == [-2.0]
    assert values_at([a, b], 2000).tolist() == []


def test_formatting():
    assert [format_steps(s) for s in (600, 1200, 7500, 50_000, 800_000, None)] == [
        "600",
        "1.2k",
        "7.5k",
        "50k",
        "800k",
        "not reached",
    ]
    assert bold_best([(-2.0, 0.5), (-1.0, 0.25), None]) == ["-2.00 ± 0.50", "**-1.00 ± 0.25**", "–"]  # noqa: RUF001


def test_random_policy_is_cached(tmp_path):
    first = random_baselines(tmp_path, ["spread-3"], 100)
    assert -200 < first["spread-3"]["mean"] < -40 and first["spread-3"]["episodes"] == 100
    cached = json.loads((tmp_path / RANDOM_FILE).read_text())
    cached["spread-3"]["mean"] = 123.0  # a cached value is used as is
    (tmp_path / RANDOM_FILE).write_text(json.dumps(cached))
    assert random_baselines(tmp_path, ["spread-3"], 100)["spread-3"]["mean"] == 123.0
