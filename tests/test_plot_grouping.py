"""
How ``marl plot`` and the report's figures group runs (issue 16): by every hyperparameter but the seed, or by
``--group-by``, naming what differs and which runs were cut. Run folders are written directly (a
``config.yml`` and an ``evaluations.npz``), without training.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from marl.bench.aggregate import RunData
from marl.bench.plan import RunSpec
from marl.bench.report_figures import figure_groups
from marl.cli import main
from marl.plotting import RunCut, group_curves, group_runs, load_run_curve
from marl.run_folder import Evaluations, RunConfig, write_run_config


def make_run(
    folder: Path, prompt: str = "none", seed: int = 0, n_timesteps: int = 300, n_envs: int = 1, eval_freq: int = 100
) -> Path:
    """
    A run folder as ``marl train`` leaves it, with only what ``marl plot`` reads.

    :param folder: Where (created).
    :param prompt: Prompt mode.
    :param seed: Seed (also shifts the returns, so that seeds differ).
    :param n_timesteps: Budget: the last evaluation is there.
    :param n_envs: The hyperparameter the tests vary.
    :param eval_freq: Steps between evaluations.
    :return: The folder.
    """
    folder.mkdir(parents=True)
    hyperparameters = {"n_envs": n_envs, "learning_rate": 0.0005, "policy_kwargs": {"net_arch": [8, 8]}}
    if prompt != "none":
        hyperparameters["prompt_config"] = {"sample_width": 15, "prune_width": 7}
    config = RunConfig("qmix", "spread-3", prompt, seed, n_timesteps, eval_freq, 2, 0, "cpu", hyperparameters)
    write_run_config(folder, config)
    steps = np.arange(eval_freq, n_timesteps + 1, eval_freq)
    returns = np.stack([steps / 100.0 + seed, steps / 100.0 + seed + 1.0], axis=1)
    Evaluations(steps, returns, np.full(returns.shape, 25)).save(folder)
    return folder


def plot(folders: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> list[str]:
    """:return: The lines ``marl plot FOLDERS EXTRA`` prints (it must succeed and write the figure)."""
    output = tmp_path / "curves.png"
    assert main(["plot", *map(str, folders), "-o", str(output), *extra]) == 0
    assert output.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return capsys.readouterr().out.splitlines()


def test_runs_differing_only_in_seed_make_one_group(tmp_path, capsys):
    first, second = make_run(tmp_path / "qmix" / "spread-3_1"), make_run(tmp_path / "qmix" / "spread-3_2", seed=1)
    (group,) = group_curves([load_run_curve(first), load_run_curve(second)])
    assert (group.label, group.n_runs, dict(group.differences), group.cuts) == ("QMIX", 2, {}, ())
    np.testing.assert_allclose(group.mean, [2.0, 3.0, 4.0])  # seed means 1.5 and 2.5, then + 1 per 100 steps
    lines = plot([first, second], tmp_path, capsys)
    assert lines == ["QMIX on spread-3: 2 run(s), 4.00 ± 0.50 at 300 timesteps", f"wrote {tmp_path / 'curves.png'}"]


def test_runs_differing_in_n_envs_make_two_labelled_groups(tmp_path, capsys):
    # The three runs: plain QMIX with n_envs 1 (shorter) and 8, QMIX+tree with 8.
    plain_1 = make_run(tmp_path / "qmix" / "spread-3_1", n_envs=1)
    plain_8 = make_run(tmp_path / "qmix" / "spread-3_2", n_envs=8, n_timesteps=400)
    tree_8 = make_run(tmp_path / "qmix_tree" / "spread-3_1", prompt="tree", n_envs=8)
    groups = group_curves([load_run_curve(folder) for folder in (plain_1, plain_8, tree_8)])
    assert [(group.label, group.n_runs) for group in groups] == [
        ("QMIX n_envs=1", 1),
        ("QMIX n_envs=8", 1),
        ("QMIX+tree n_envs=8", 1),  # told from plain QMIX with n_envs 1; its prompt_config tells it from none
    ]
    assert groups[1].x[-1] == 400  # not cut to the other group's budget
    lines = plot([plain_1, plain_8, tree_8], tmp_path, capsys)
    assert "QMIX n_envs=1 on spread-3: 1 run(s), 3.50 ± 0.00 at 300 timesteps" in lines
    assert "QMIX n_envs=8 on spread-3: 1 run(s), 4.50 ± 0.00 at 400 timesteps" in lines
    assert any(line.startswith("QMIX on spread-3: 2 curves, its runs differ in n_envs (--group-by") for line in lines)


def test_other_hyperparameters_are_named_only_where_they_differ(tmp_path):
    small = make_run(tmp_path / "a")
    config = RunConfig("qmix", "spread-3", "none", 1, 300, 100, 2, 0, "cpu", {"n_envs": 1, "learning_rate": 0.0005})
    config.hyperparameters["policy_kwargs"] = {"net_arch": [16, 16]}
    wide = make_run(tmp_path / "b")
    write_run_config(wide, config)
    labels = [group.label for group in group_runs([load_run_curve(small), load_run_curve(wide)])]
    assert labels == ["QMIX policy_kwargs.net_arch=[8, 8]", "QMIX policy_kwargs.net_arch=[16, 16]"]


def test_group_by_algo_prompt_merges_and_prints_what_differed(tmp_path, capsys):
    plain_1 = make_run(tmp_path / "qmix" / "spread-3_1", n_envs=1)
    plain_8 = make_run(tmp_path / "qmix" / "spread-3_2", n_envs=8, seed=1)
    tree_8 = make_run(tmp_path / "qmix_tree" / "spread-3_1", prompt="tree", n_envs=8)
    lines = plot([plain_1, plain_8, tree_8], tmp_path, capsys, "--group-by", "algo,prompt")
    assert lines == [
        "QMIX on spread-3: 2 run(s), 4.00 ± 0.50 at 300 timesteps",
        f"  runs differ in n_envs: 1 ({plain_1}), 8 ({plain_8})",
        "QMIX+tree on spread-3: 1 run(s), 3.50 ± 0.00 at 300 timesteps",
        f"wrote {tmp_path / 'curves.png'}",
    ]
    # A hyperparameter can be a key too; "task" (or "env") is implied.
    labels = [group.label for group in group_runs([load_run_curve(plain_1), load_run_curve(plain_8)], ["n_envs"])]
    assert labels == ["QMIX n_envs=1", "QMIX n_envs=8"]


def test_group_by_a_name_no_run_has_is_an_error(tmp_path, capsys):
    folder = make_run(tmp_path / "run")
    assert main(["plot", str(folder), "-o", str(tmp_path / "c.png"), "--group-by", "algo,lr"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("marl: error: cannot group by ['lr']") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "c.png").exists()


def test_a_shorter_run_in_a_group_is_reported_cut(tmp_path, capsys):
    short = make_run(tmp_path / "qmix" / "spread-3_1", n_timesteps=300)
    long = make_run(tmp_path / "qmix" / "spread-3_2", n_timesteps=500, seed=1)
    (group,) = group_curves([load_run_curve(short), load_run_curve(long)])
    assert group.x.tolist() == [100.0, 200.0, 300.0] and group.cuts == (RunCut(long, 100.0, 500.0),)
    lines = plot([short, long], tmp_path, capsys)
    assert lines[:2] == [
        "QMIX on spread-3: 2 run(s), 4.00 ± 0.50 at 300 timesteps",
        f"  cut {long} at 300 timesteps (evaluated to 500)",
    ]


def test_a_run_evaluated_more_often_is_cut_at_the_start_and_its_eval_freq_listed(tmp_path):
    sparse = make_run(tmp_path / "a", eval_freq=100)
    dense = make_run(tmp_path / "b", eval_freq=50, seed=1)
    (group,) = group_curves([load_run_curve(sparse), load_run_curve(dense)])
    assert group.notes() == [
        f"runs differ in eval_freq: 100 ({sparse}), 50 ({dense})",
        f"cut {dense} before 100 timesteps (evaluated from 50)",
    ]


def test_report_figures_split_a_method_the_same_way(tmp_path):
    folders = [make_run(tmp_path / f"seed{seed}", seed=seed, n_envs=n) for seed, n in ((0, 1), (1, 8), (2, 1))]
    runs = []
    for seed, folder in enumerate(folders):
        spec = RunSpec(f"qmix/spread-3/seed{seed}", "qmix", "none", "spread-3", seed, 300, 100, 2, 0)
        runs.append(RunData(spec, load_run_curve(folder), {}, None, None, 300, True))
    groups = figure_groups(runs)
    assert [(settings, [run.spec.seed for run in members]) for settings, members in groups] == [
        ("n_envs=1", [0, 2]),
        ("n_envs=8", [1]),
    ]
    assert figure_groups([runs[0], runs[2]]) == [("", [runs[0], runs[2]])]


def with_win_rates(folder: Path, win_rates: np.ndarray) -> Path:
    """:return: The run folder, its ``evaluations.npz`` rewritten with ``win_rates`` (as a SMAX run logs them)."""
    with np.load(folder / "evaluations.npz") as archive:
        arrays = {name: archive[name] for name in archive.files}
    np.savez(folder / "evaluations.npz", **arrays, win_rates=win_rates)
    return folder


def test_win_rates_are_averaged_printed_and_drawn_in_a_second_row(tmp_path, capsys):
    folders = [
        with_win_rates(make_run(tmp_path / "seed0"), np.array([0.0, 0.5, 1.0])),
        with_win_rates(make_run(tmp_path / "seed1", seed=1), np.array([0.0, 0.25, 0.5])),
    ]
    (group,) = group_curves([load_run_curve(folder) for folder in folders])
    assert group.win_rate is not None
    assert group.win_rate[0].tolist() == [0.0, 0.375, 0.75] and group.win_rate[1].tolist() == [0.0, 0.125, 0.25]
    assert (
        plot(folders, tmp_path, capsys)[0]
        == "QMIX on spread-3: 2 run(s), 4.00 ± 0.50, win rate 0.75 ± 0.25 at 300 timesteps"
    )
    assert iio.imread(tmp_path / "curves.png").shape[0] == 800  # two rows of 4-inch panels at 100 dpi


def test_a_task_without_wins_has_no_win_rate(tmp_path, capsys):
    plain = make_run(tmp_path / "plain")
    mismatched = with_win_rates(make_run(tmp_path / "resumed"), np.array([1.0]))  # not one per evaluation
    assert load_run_curve(plain).win_rates is None and load_run_curve(mismatched).win_rates is None
    (group,) = group_curves([load_run_curve(plain), load_run_curve(mismatched)])
    assert group.win_rate is None
    assert "win rate" not in plot([plain], tmp_path, capsys)[0]
    assert iio.imread(tmp_path / "curves.png").shape[0] == 400
