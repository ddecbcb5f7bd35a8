"""
Learning curves from run folders: mean ± std across seeds of the evaluation returns, one line per group of
runs, one panel per task.

Grouping (:func:`group_runs`): runs are grouped by algorithm, prompt mode, task and every resolved
hyperparameter of their ``config.yml`` (its ``hyperparameters``, ``n_envs`` included, nested mappings compared
field by field: ``prompt_config.sample_width``), so that a curve averages runs that differ in their seed only.
These ``config.yml`` fields never split a group:

- ``seed``: what the mean and std are taken over;
- ``n_timesteps``: how long the run trained, not how. Runs of the same settings and different budgets make one
  curve on the steps all of them have (see Alignment), and each run cut there is reported (:class:`RunCut`);
- ``eval_freq`` and ``eval_episodes``: when, and on how many episodes, the policy was evaluated, not how it
  trained (a run evaluated at other steps is interpolated); runs that differ in them are listed
  (:attr:`GroupCurve.differences`);
- ``save_freq``, ``device``, ``conf`` and ``params``: checkpointing, hardware, and where the hyperparameters came
  from (the zoo file and the ``--params`` as typed: the resolved values they gave are what is compared).

``group_by`` (``marl plot --group-by algo,prompt``) names the grouping keys instead: ``algo``, ``prompt``,
``task`` (or ``env``) and hyperparameter names; the task is always one, as each task has its own panel. The runs
it merges may differ in anything else, and each group lists what did (:attr:`GroupCurve.differences`).

Labels: a group's legend label is its algorithm and prompt mode (``"QMIX+tree"``), followed by the value of each
grouping hyperparameter that tells it from another group of the same algorithm on the same task
(``"QMIX n_envs=8"``): one that both groups set to different values, or one that only one of two groups of the
same prompt mode sets (a prompted group and a plain one do not differ by the ``prompt_config`` only the
prompted one has).

Alignment: a run's curve is the mean return of each of its evaluations. The runs of one group are compared
on the range that all of them cover (from the latest first evaluation to the earliest last one), at every
evaluation step any of them has in that range; a run is linearly interpolated at the steps it did not
evaluate at. Runs that share their evaluation steps (same ``--eval-freq``) are thus not interpolated at all.

Win rate: where every run of a group logged one at each evaluation (``win_rates`` in ``evaluations.npz``: SMAX),
its mean ± std is aligned the same way and drawn in a second row of panels.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from marl.registry import prompt_label
from marl.run_folder import (
    CONFIG_FILE,
    EPISODES_COLUMN,
    EVALUATIONS_FILE,
    PROMPT_NONE,
    TIMESTEPS_COLUMN,
    RunConfig,
    read_evaluations,
    read_progress,
    read_run_config,
)

#: What the x axis may count.
X_AXES = ("timesteps", "episodes")
_X_LABELS = {"timesteps": "env steps", "episodes": "training episodes"}
#: The run identity keys of ``group_by`` (``env`` is accepted for ``task``).
IDENTITY_KEYS = ("algo", "prompt", "task")
#: ``config.yml`` fields that never split a group but are listed when its runs differ in them.
LISTED_FIELDS = ("eval_freq", "eval_episodes")


class _Unset:
    """The value of a hyperparameter that a run does not set."""

    def __repr__(self) -> str:
        return "unset"


UNSET: Any = _Unset()
#: The values a setting takes within a group, each with the runs that have it (in the order given).
Difference = tuple[tuple[Any, tuple[Path, ...]], ...]


@dataclass(frozen=True)
class RunCurve:
    """
    One run's evaluation curve.

    :param folder: The run folder.
    :param config: Its ``config.yml``.
    :param x: ``[n_evals]`` where each evaluation ran (env steps or training episodes).
    :param returns: ``[n_evals]`` mean evaluation return.
    :param win_rates: ``[n_evals]`` share of the evaluation episodes won, ``None`` for a task without wins.
    """

    folder: Path
    config: RunConfig
    x: np.ndarray
    returns: np.ndarray
    win_rates: np.ndarray | None = None


@dataclass(frozen=True)
class RunGroup:
    """
    Runs averaged into one curve (see the module docstring).

    :param algo: Algorithm name (the names joined by ``/`` where ``group_by`` merged several).
    :param prompt: Prompt mode (likewise).
    :param env: Task id.
    :param runs: The runs, in the order given.
    :param settings: The grouping hyperparameters that its runs set, in ``config.yml`` order, with their values.
    :param named: Those of ``settings`` that tell it from another group (see the module docstring).
    :param differences: What its runs differ in (``config.yml`` fields that do not split a group, and with
        ``group_by`` everything it leaves out), each with the runs of each value.
    """

    algo: str
    prompt: str
    env: str
    runs: tuple[RunCurve, ...]
    settings: Mapping[str, Any] = field(default_factory=dict)
    named: tuple[tuple[str, Any], ...] = ()
    differences: Mapping[str, Difference] = field(default_factory=dict)

    @property
    def settings_label(self) -> str:
        """:return: The named settings, e.g. ``"n_envs=8"`` (empty when none is named)."""
        return " ".join(f"{name}={format_value(value)}" for name, value in self.named)

    @property
    def label(self) -> str:
        """:return: The legend label, e.g. ``"QMIX+tree"`` or ``"QMIX n_envs=8"``."""
        base = self.algo.upper() + ("" if self.prompt == PROMPT_NONE else f"+{self.prompt}")
        return f"{base} {self.settings_label}" if self.named else base


@dataclass(frozen=True)
class RunCut:
    """
    A run of a group that has evaluations outside the group's common range, which its curve leaves out.

    :param folder: The run folder.
    :param first: Its first evaluation (x).
    :param last: Its last evaluation (x).
    """

    folder: Path
    first: float
    last: float


@dataclass(frozen=True)
class GroupCurve:
    """
    Runs of one group (see :func:`group_runs`) on a common x grid.

    :param algo: Algorithm name.
    :param prompt: Prompt mode.
    :param env: Task id.
    :param label: Legend label, e.g. ``"QMIX+tree"`` or ``"QMIX n_envs=8"``.
    :param x: ``[n_points]`` the common grid.
    :param mean: ``[n_points]`` mean over runs.
    :param std: ``[n_points]`` standard deviation over runs (0 for one run).
    :param n_runs: Runs in the group.
    :param named: The settings its label names, with their values.
    :param differences: What its runs differ in (:attr:`RunGroup.differences`).
    :param cuts: Its runs that were evaluated outside ``x``'s range.
    :param win_rate: Mean and std over runs of the win rate on ``x``, ``None`` unless every run has one.
    """

    algo: str
    prompt: str
    env: str
    label: str
    x: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    n_runs: int
    named: tuple[tuple[str, Any], ...] = ()
    differences: Mapping[str, Difference] = field(default_factory=dict)
    cuts: tuple[RunCut, ...] = ()
    win_rate: tuple[np.ndarray, np.ndarray] | None = None

    def summary(self, x_axis: str = "timesteps") -> str:
        """:return: One line: the group, its runs and its final mean ± std return (and win rate, where it has one)."""
        text = f"{self.label} on {self.env}: {self.n_runs} run(s), {self.mean[-1]:.2f} ± {self.std[-1]:.2f}"
        if self.win_rate is not None:
            text += f", win rate {self.win_rate[0][-1]:.2f} ± {self.win_rate[1][-1]:.2f}"
        return f"{text} at {self.x[-1]:.0f} {x_axis}"

    def notes(self, x_axis: str = "timesteps") -> list[str]:
        """
        :param x_axis: What the x values count (in the text).
        :return: One line per setting its runs differ in and per run cut to the common range.
        """
        lines = [f"runs differ in {name}: {format_difference(values)}" for name, values in self.differences.items()]
        start, end = float(self.x[0]), float(self.x[-1])
        for cut in self.cuts:
            parts = [f"at {end:.0f} {x_axis} (evaluated to {cut.last:.0f})"] if cut.last > end else []
            parts += [f"before {start:.0f} {x_axis} (evaluated from {cut.first:.0f})"] if cut.first < start else []
            lines.append(f"cut {cut.folder} " + " and ".join(parts))
        return lines


def format_value(value: Any) -> str:
    """:return: A setting's value as ``config.yml`` writes it (``true``, ``null``, ``0.0005``, ``[64, 64]``)."""
    if isinstance(value, bool):
        return str(value).lower()
    if value is None:
        return "null"
    if isinstance(value, tuple):
        return "[" + ", ".join(map(format_value, value)) + "]"
    return str(value)


def format_difference(values: Difference) -> str:
    """:return: e.g. ``"1 (logs/qmix/spread-3_1), 8 (logs/qmix/spread-3_2)"``."""
    return ", ".join(f"{format_value(value)} ({', '.join(map(str, folders))})" for value, folders in values)


def load_run_curve(folder: str | os.PathLike[str], x_axis: str = "timesteps") -> RunCurve:
    """
    Read one run's evaluation curve.

    :param folder: A run folder with ``config.yml`` and ``evaluations.npz``.
    :param x_axis: ``"timesteps"`` or ``"episodes"`` (training episodes finished by each evaluation,
        interpolated from ``progress.csv``).
    :return: The curve.
    """
    if x_axis not in X_AXES:
        raise ValueError(f"x axis must be one of {list(X_AXES)}, got {x_axis!r}")
    folder = Path(folder)
    config = read_run_config(folder)
    evaluations = read_evaluations(folder)
    if evaluations is None or len(evaluations.timesteps) == 0:
        raise ValueError(f"{folder} has no evaluations yet (evaluations.npz is written every --eval-freq steps)")
    x = evaluations.timesteps.astype(np.float64)
    if x_axis == "episodes":
        progress = read_progress(folder)
        if EPISODES_COLUMN not in progress or TIMESTEPS_COLUMN not in progress:
            raise ValueError(f"{folder}/progress.csv has no {EPISODES_COLUMN} and {TIMESTEPS_COLUMN} columns")
        known = ~np.isnan(progress[EPISODES_COLUMN]) & ~np.isnan(progress[TIMESTEPS_COLUMN])
        steps, episodes = progress[TIMESTEPS_COLUMN][known], progress[EPISODES_COLUMN][known]
        order = np.argsort(steps, kind="stable")
        x = np.interp(x, np.concatenate([[0.0], steps[order]]), np.concatenate([[0.0], episodes[order]]))
    return RunCurve(folder, config, x, evaluations.results.mean(axis=1), read_win_rates(folder))


def read_win_rates(folder: str | os.PathLike[str]) -> np.ndarray | None:
    """
    :param folder: A run folder.
    :return: ``[n_evals]`` the win rate of each evaluation (``evaluations.npz``'s ``win_rates``), ``None`` when
        the task has no wins or the file does not hold one per evaluation.
    """
    with np.load(Path(folder) / EVALUATIONS_FILE) as archive:
        if "win_rates" not in archive or len(archive["win_rates"]) != len(archive["timesteps"]):
            return None
        return archive["win_rates"].astype(np.float64)


# ---- grouping --------------------------------------------------------------------------------------------


def run_settings(config: RunConfig) -> dict[str, Any]:
    """
    A run's resolved hyperparameters, flat and hashable: nested mappings become dotted names
    (``prompt_config.sample_width``), lists become tuples.

    :param config: The run's ``config.yml``.
    :return: Name to value, in ``config.yml`` order.
    """
    return _flatten(config.hyperparameters)


def _flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = _freeze(value)
    return flat


def _freeze(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(item) for item in value)
    if isinstance(value, Mapping):
        return tuple(sorted((str(key), _freeze(item)) for key, item in value.items()))
    return value


def _described(config: RunConfig) -> dict[str, Any]:
    """:return: Everything a run is grouped by or compared on: hyperparameters, identity, listed fields."""
    listed = {name: getattr(config, name) for name in LISTED_FIELDS}
    return {**run_settings(config), **listed, "algo": config.algo, "prompt": config.prompt, "task": config.env}


def _grouping_names(curves: Sequence[RunCurve], group_by: Sequence[str] | None) -> tuple[str, ...] | None:
    """:return: ``group_by`` checked, ``env`` read as ``task``, the task added; ``None`` for the default."""
    if group_by is None:
        return None
    known = set(IDENTITY_KEYS).union(*(run_settings(curve.config) for curve in curves))
    names = ["task", *("task" if name == "env" else name for name in group_by)]
    unknown = [name for name in names if name not in known]
    if unknown:
        settings = ", ".join(sorted(known - set(IDENTITY_KEYS)))
        raise ValueError(
            f"cannot group by {unknown}: valid: {', '.join(IDENTITY_KEYS)} or a hyperparameter of these runs "
            f"({settings})"
        )
    return tuple(dict.fromkeys(names))


def _group_key(curve: RunCurve, names: tuple[str, ...] | None) -> tuple[tuple[str, Any], ...]:
    described = _described(curve.config)
    keys = [*IDENTITY_KEYS, *run_settings(curve.config)] if names is None else names
    return tuple(sorted((name, described.get(name, UNSET)) for name in keys))


def _joined(values: Sequence[str]) -> str:
    return "/".join(dict.fromkeys(values))


def _differences(runs: Sequence[RunCurve], key: tuple[tuple[str, Any], ...]) -> dict[str, Difference]:
    grouped = {name for name, _ in key}
    described = [_described(run.config) for run in runs]
    names = [name for name in dict.fromkeys(n for d in described for n in d) if name not in grouped]
    differences = {}
    for name in names:
        values: dict[Any, list[Path]] = {}
        for run, settings in zip(runs, described):
            values.setdefault(settings.get(name, UNSET), []).append(run.folder)
        if len(values) > 1:
            differences[name] = tuple((value, tuple(folders)) for value, folders in values.items())
    return differences


def _make_group(runs: Sequence[RunCurve], key: tuple[tuple[str, Any], ...]) -> RunGroup:
    grouped = dict(key)
    first = run_settings(runs[0].config)
    settings = {name: first[name] for name in first if name in grouped}
    return RunGroup(
        algo=_joined([run.config.algo for run in runs]),
        prompt=_joined([run.config.prompt for run in runs]),
        env=runs[0].config.env,
        runs=tuple(runs),
        settings=settings,
        differences=_differences(runs, key),
    )


def _tells_apart(name: str, group: RunGroup, other: RunGroup) -> bool:
    """:return: Whether the setting ``name`` of ``group`` tells it from ``other`` (see the module docstring)."""
    if name in other.settings:
        return other.settings[name] != group.settings[name]
    return other.prompt == group.prompt


def _named(group: RunGroup, groups: Sequence[RunGroup]) -> tuple[tuple[str, Any], ...]:
    peers = [other for other in groups if other is not group and (other.env, other.algo) == (group.env, group.algo)]
    return tuple(
        (name, value)
        for name, value in group.settings.items()
        if any(_tells_apart(name, group, other) for other in peers)
    )


def group_runs(curves: Sequence[RunCurve], group_by: Sequence[str] | None = None) -> list[RunGroup]:
    """
    Group runs for averaging: by algorithm, prompt mode, task and every hyperparameter but the seed, or by
    ``group_by`` and the task (see the module docstring).

    :param curves: Runs, in any order.
    :param group_by: Grouping keys (``algo``, ``prompt``, ``task``, hyperparameter names), ``None`` for all.
    :return: One entry per group, sorted by task, then algorithm, then prompt mode, then first run given.
    :raises ValueError: ``group_by`` names something that is neither a key nor a hyperparameter of the runs.
    """
    names = _grouping_names(curves, group_by)
    members: dict[tuple[tuple[str, Any], ...], list[RunCurve]] = {}
    for curve in curves:
        members.setdefault(_group_key(curve, names), []).append(curve)
    groups = [_make_group(runs, key) for key, runs in members.items()]
    groups.sort(key=lambda group: (group.env, group.algo, group.prompt))
    return [RunGroup(g.algo, g.prompt, g.env, g.runs, g.settings, _named(g, groups), g.differences) for g in groups]


# ---- aggregation and figure ------------------------------------------------------------------------------


def common_range(curves: Sequence[RunCurve]) -> tuple[float, float]:
    """
    :param curves: Runs of one group.
    :return: The x range that all of them cover, from the latest first evaluation to the earliest last one.
    :raises ValueError: They share no range.
    """
    start = max(float(curve.x[0]) for curve in curves)
    end = min(float(curve.x[-1]) for curve in curves)
    if start > end:
        folders = ", ".join(str(curve.folder) for curve in curves)
        raise ValueError(f"runs {folders} share no evaluation range (one ends before another starts)")
    return start, end


def aggregate(curves: Sequence[RunCurve]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Mean and std across runs on their common x range (see the module docstring).

    :param curves: Runs of one group.
    :return: The grid, the mean and the std, each ``[n_points]``.
    """
    start, end = common_range(curves)
    grid = np.unique(np.concatenate([curve.x[(curve.x >= start) & (curve.x <= end)] for curve in curves]))
    values = np.stack([np.interp(grid, curve.x, curve.returns) for curve in curves])
    return grid, values.mean(axis=0), values.std(axis=0)


def cut_runs(curves: Sequence[RunCurve]) -> tuple[RunCut, ...]:
    """:return: The runs of a group evaluated outside its common range (:func:`common_range`)."""
    start, end = common_range(curves)
    return tuple(
        RunCut(curve.folder, float(curve.x[0]), float(curve.x[-1]))
        for curve in curves
        if curve.x[0] < start or curve.x[-1] > end
    )


def group_curves(curves: Sequence[RunCurve], group_by: Sequence[str] | None = None) -> list[GroupCurve]:
    """
    Group runs (:func:`group_runs`) and aggregate each group.

    :param curves: Runs, in any order.
    :param group_by: Grouping keys, ``None`` for algorithm, prompt mode, task and every hyperparameter.
    :return: One entry per group, sorted by task, then algorithm, then prompt mode.
    """
    result = []
    for group in group_runs(curves, group_by):
        x, mean, std = aggregate(group.runs)
        win_rate = None
        wins = [replace(run, returns=run.win_rates) for run in group.runs if run.win_rates is not None]
        if len(wins) == len(group.runs):
            win_rate = aggregate(wins)[1:]
        result.append(
            GroupCurve(
                group.algo,
                group.prompt,
                group.env,
                group.label,
                x,
                mean,
                std,
                len(group.runs),
                named=group.named,
                differences=group.differences,
                cuts=cut_runs(group.runs),
                win_rate=win_rate,
            )
        )
    return result


def plot_learning_curves(
    groups: Sequence[GroupCurve], output: str | os.PathLike[str], title: str | None = None, x_axis: str = "timesteps"
) -> None:
    """
    Draw one panel per task, one line (mean) and band (± std) per group, and save the figure.

    :param groups: From :func:`group_curves`.
    :param output: Image file; the format follows its suffix (``.png``, ``.pdf``, ``.svg``).
    :param title: Figure title.
    :param x_axis: What the x values count (axis label).
    """
    if not groups:
        raise ValueError("no runs to plot")
    envs = sorted({group.env for group in groups})
    with_wins = any(group.win_rate is not None for group in groups)
    figure = Figure(figsize=(5.0 * len(envs), 4.0 * (1 + with_wins)), layout="constrained")
    FigureCanvasAgg(figure)  # headless rendering, whatever matplotlib backend is configured
    axes = figure.subplots(1 + with_wins, len(envs), squeeze=False)
    for column, env in enumerate(envs):
        members = [g for g in groups if g.env == env]
        _draw_panel(axes[0][column], env, [(g, g.mean, g.std) for g in members], x_axis, "evaluation return")
        if with_wins:
            wins = [(g, *g.win_rate) for g in members if g.win_rate is not None]
            if wins:
                _draw_panel(axes[1][column], env, wins, x_axis, "win rate")
            else:
                axes[1][column].set_axis_off()  # a task without wins
    if title:
        figure.suptitle(title)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(output, dpi=100)


def _draw_panel(
    ax: Any, env: str, curves: Sequence[tuple[GroupCurve, np.ndarray, np.ndarray]], x_axis: str, what: str
) -> None:
    """Draw one panel: a line (mean) and band (± std) per group, of its return or its win rate."""
    for group, mean, std in curves:
        (line,) = ax.plot(group.x, mean, label=f"{group.label} ({group.n_runs} run{'s' * (group.n_runs > 1)})")
        ax.fill_between(group.x, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    ax.set_title(env)
    ax.set_xlabel(_X_LABELS[x_axis])
    ax.set_ylabel(f"{what} (mean ± std over runs)")
    ax.grid(alpha=0.3)
    ax.legend()


def expand_run_paths(paths: list[str]) -> list[Path]:
    """
    Run folders from the command line: folders, globs (expanded here when the shell did not), and folders
    of runs (every run folder below them).

    :param paths: The arguments.
    :return: Run folders, without duplicates, in the order given.
    """
    folders: list[Path] = []
    for text in paths:
        matches = sorted(glob.glob(text)) if any(c in text for c in "*?[") else [text]
        if not matches or not Path(matches[0]).exists():
            raise FileNotFoundError(f"no run folder matches {text!r}")
        for match in map(Path, matches):
            if not match.is_dir():
                raise ValueError(f"{match} is not a run folder")
            below = [match] if (match / CONFIG_FILE).is_file() else sorted(p.parent for p in match.rglob(CONFIG_FILE))
            if not below:
                raise FileNotFoundError(f"{match} is not a run folder (no {CONFIG_FILE}) and holds none")
            folders.extend(folder for folder in below if folder not in folders)
    return folders


def split_notes(groups: list[GroupCurve]) -> list[str]:
    """
    :param groups: From :func:`marl.plotting.group_curves` (default grouping).
    :return: One line per algorithm and prompt mode drawn as several curves, naming what their runs differ in.
    """
    split: dict[tuple[str, str, str], list[GroupCurve]] = {}
    for group in groups:
        split.setdefault((group.env, group.algo, group.prompt), []).append(group)
    notes = []
    for (env, algo, prompt), members in split.items():
        if len(members) > 1:
            names = ", ".join(dict.fromkeys(name for group in members for name, _ in group.named))
            method = prompt_label(algo, prompt)
            notes.append(
                f"{method} on {env}: {len(members)} curves, its runs differ in {names} "
                "(--group-by algo,prompt draws one, listing the differences)"
            )
    return notes
