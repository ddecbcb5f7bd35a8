"""evaluations.npz: win rates survive truncation at a resume point and a resumed callback's rewrite."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from marl.experiment import _restore_evaluations
from marl.run_folder import Evaluations, read_evaluations


def evaluations(win_rates: np.ndarray | None) -> Evaluations:
    steps = np.array([1000, 2000, 3000])
    return Evaluations(steps, np.arange(6.0).reshape(3, 2), np.full((3, 2), 25), win_rates)


def test_win_rates_are_kept_through_truncation_and_read_back(tmp_path):
    evaluations(np.array([0.0, 0.5, 1.0])).up_to(2000).save(tmp_path)
    read = read_evaluations(tmp_path)
    np.testing.assert_array_equal(read.timesteps, [1000, 2000])
    np.testing.assert_array_equal(read.win_rates, [0.0, 0.5])


def test_a_task_without_wins_writes_none_and_a_short_win_rate_list_is_ignored(tmp_path):
    evaluations(None).save(tmp_path)
    assert read_evaluations(tmp_path).win_rates is None
    assert "win_rates" not in np.load(tmp_path / "evaluations.npz")
    np.savez(
        tmp_path / "evaluations.npz", timesteps=[1, 2], results=[[0.0], [1.0]], ep_lengths=[[1], [1]], win_rates=[1]
    )
    assert read_evaluations(tmp_path).win_rates is None


def test_a_resumed_evaluation_callback_gets_its_win_rates_back(tmp_path):
    evaluations(np.array([0.0, 0.5, 1.0])).save(tmp_path)
    callback = SimpleNamespace(evaluations_win_rates=[])
    _restore_evaluations(callback, tmp_path)
    assert callback.evaluations_win_rates == [0.0, 0.5, 1.0]
    assert callback.evaluations_timesteps == [1000, 2000, 3000]
