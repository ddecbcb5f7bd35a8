"""
The layout of one training run's folder, and reading and writing what is in it.

``<log_root>/<algo>[_<prompt>]/<env>_<k>/`` (or a folder named by the caller, see :func:`prepare_run_folder`)
holds ``config.yml`` (:class:`RunConfig`), ``progress.csv`` and TensorBoard events (SB3's logger),
``evaluations.npz`` and ``best_model.zip`` (the evaluation callback), ``model.zip`` (the final model) and
``checkpoints/`` (see :mod:`marl.checkpointing`).
"""

from __future__ import annotations

import csv
import os
import re
import sys
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import CSVOutputFormat, HumanOutputFormat, KVWriter, Logger, make_output_format

from marl.registry import ALGOS, PROMPT_NONE, prompt_label
from marl.zoo_config import load_yaml_file

CONFIG_FILE = "config.yml"
PROGRESS_FILE = "progress.csv"
EVALUATIONS_FILE = "evaluations.npz"
FINAL_MODEL_FILE = "model.zip"
BEST_MODEL_FILE = "best_model.zip"
#: The progress.csv column that orders rows in time (written by every dump of the multi-agent learners).
TIMESTEPS_COLUMN = "time/total_timesteps"
#: The progress.csv column of finished training episodes (in every row of a run, see EpisodeCountCallback).
EPISODES_COLUMN = "time/episodes"


@dataclass
class RunConfig:
    """
    Everything that defines a run: what ``config.yml`` holds, enough to resume or re-run it.

    :param algo: ``"qmix"``, ``"iql"``, ``"vdn"`` or ``"drqn"``.
    :param env: Task id, e.g. ``"spread-3"`` (for ``drqn`` a gymnasium id, e.g. ``"spread-1"``).
    :param prompt: ``"none"``, ``"tree"`` or ``"pool"``.
    :param seed: Seed of the model (and, offset, of its evaluation envs).
    :param n_timesteps: Env steps of the whole run.
    :param eval_freq: Evaluate every this many env steps (0: never).
    :param eval_episodes: Episodes per evaluation.
    :param save_freq: Checkpoint every this many env steps (0: never).
    :param device: Torch device.
    :param hyperparameters: The algorithm's resolved constructor arguments (with the full ``prompt_config``
        for prompted runs); a multi-agent run's config written before ``env_backend`` existed reads as
        ``env_backend: mpe2``, the envs it was trained on.
    :param conf: The zoo config file they came from.
    :param params: The ``--params`` overrides as given.
    """

    algo: str
    env: str
    prompt: str
    seed: int
    n_timesteps: int
    eval_freq: int
    eval_episodes: int
    save_freq: int
    device: str
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    conf: str | None = None
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """:return: e.g. ``"QMIX+tree"`` or ``"IQL"`` (legend of the plots)."""
        return prompt_label(self.algo, self.prompt)

    def to_dict(self) -> dict[str, Any]:
        """:return: A plain mapping, the content of ``config.yml``."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Any, source: str = CONFIG_FILE) -> RunConfig:
        """
        Inverse of :meth:`to_dict`, checking that every field is there with the right type.

        :param data: The mapping read from ``config.yml``.
        :param source: Name of the file in error messages.
        :return: The config.
        """
        if not isinstance(data, dict):
            raise ValueError(f"{source} must be a mapping of run settings, got {type(data).__name__}")
        names = [f.name for f in fields(cls)]
        required = [f.name for f in fields(cls) if f.name not in ("hyperparameters", "conf", "params")]
        missing = [name for name in required if name not in data]
        unknown = sorted(set(data) - set(names))
        if missing or unknown:
            raise ValueError(f"{source}: missing keys {missing}, unknown keys {unknown}; expected keys {names}")
        for name in ("algo", "env", "prompt", "device"):
            if not isinstance(data[name], str):
                raise ValueError(f"{source}: {name} must be a string, got {data[name]!r}")
        for name in ("seed", "n_timesteps", "eval_freq", "eval_episodes", "save_freq"):
            if isinstance(data[name], bool) or not isinstance(data[name], int) or data[name] < 0:
                raise ValueError(f"{source}: {name} must be an integer >= 0, got {data[name]!r}")
        for name in ("hyperparameters", "params"):
            if not isinstance(data.get(name, {}), dict):
                raise ValueError(f"{source}: {name} must be a mapping, got {data[name]!r}")
        config = cls(**data)
        legacy = ALGOS[config.algo].legacy_env_backend if config.algo in ALGOS else None
        if legacy is not None and "env_backend" not in config.hyperparameters:
            config.hyperparameters = {**config.hyperparameters, "env_backend": legacy}
        return config


def run_group_folder(log_root: str | os.PathLike[str], algo: str, prompt: str) -> Path:
    """:return: ``<log_root>/<algo>`` for plain runs, ``<log_root>/<algo>_<prompt>`` for prompted ones."""
    return Path(log_root) / (algo if prompt == PROMPT_NONE else f"{algo}_{prompt}")


def create_run_folder(log_root: str | os.PathLike[str], algo: str, prompt: str, env: str) -> Path:
    """
    Make the next run folder ``<group>/<env>_<k>``, with ``k`` one more than the largest taken (from 1).

    :param log_root: The ``-f`` folder.
    :param algo: Algorithm name.
    :param prompt: Prompt mode (``"none"`` for plain).
    :param env: Task id.
    :return: The new, empty folder.
    """
    group = run_group_folder(log_root, algo, prompt)
    group.mkdir(parents=True, exist_ok=True)
    pattern = re.compile(rf"{re.escape(env)}_(\d+)")
    taken = [int(match.group(1)) for path in group.iterdir() if (match := pattern.fullmatch(path.name))]
    k = max(taken, default=0) + 1
    while True:
        folder = group / f"{env}_{k}"
        try:
            folder.mkdir()  # exist_ok=False: two runs started at once never share a folder
            return folder
        except FileExistsError:
            k += 1


def prepare_run_folder(folder: str | os.PathLike[str]) -> Path:
    """
    Make a run folder the caller names (``marl train --run-folder``, each run of ``marl bench``).

    :param folder: The folder; it may exist (holding, say, a log) but may hold no run yet.
    :return: It, created.
    :raises FileExistsError: It holds a run (a ``config.yml``) already.
    """
    folder = Path(folder)
    if (folder / CONFIG_FILE).is_file():
        raise FileExistsError(f"{folder} holds a run already; continue it with marl train --resume {folder}")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def write_run_config(folder: str | os.PathLike[str], config: RunConfig) -> None:
    """Write ``config.yml`` into ``folder``."""
    text = yaml.safe_dump(config.to_dict(), sort_keys=False, default_flow_style=False)
    (Path(folder) / CONFIG_FILE).write_text(text)


def read_run_config(folder: str | os.PathLike[str]) -> RunConfig:
    """
    Read a run folder's ``config.yml``.

    :param folder: The run folder.
    :return: The config.
    :raises FileNotFoundError: No such folder, or no ``config.yml`` in it.
    :raises ValueError: The file is not a run config.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"No run folder at {folder}")
    path = folder / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{folder} is not a run folder: it has no {CONFIG_FILE}")
    data = load_yaml_file(path)
    return RunConfig.from_dict(data, source=str(path))


class EpisodeCountCallback(BaseCallback):
    """
    Records the finished training episodes (``time/episodes``) at every step, so that every row of
    ``progress.csv``, evaluation rows included, maps its timesteps to episodes (``marl plot --x episodes``).
    Place it before the evaluation callback.
    """

    def _on_step(self) -> bool:
        # Every finished episode goes to the replay buffer, whose count survives a resume.
        storage = self.model.episode_storage  # type: ignore[attr-defined]
        self.logger.record(EPISODES_COLUMN, storage.n_added, exclude="tensorboard")
        return True


# ---- evaluations and progress ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Evaluations:
    """
    The content of ``evaluations.npz`` (SB3's ``EvalCallback`` format).

    :param timesteps: ``[n_evals]`` steps at which each evaluation ran.
    :param results: ``[n_evals, n_episodes]`` returns.
    :param ep_lengths: ``[n_evals, n_episodes]`` episode lengths.
    :param win_rates: ``[n_evals]`` shares of won episodes, for tasks that report wins (SMAX), else ``None``.
    """

    timesteps: np.ndarray
    results: np.ndarray
    ep_lengths: np.ndarray
    win_rates: np.ndarray | None = None

    def up_to(self, timesteps: int) -> Evaluations:
        """:return: The evaluations run at or before ``timesteps``."""
        keep = self.timesteps <= timesteps
        wins = None if self.win_rates is None else self.win_rates[keep]
        return Evaluations(self.timesteps[keep], self.results[keep], self.ep_lengths[keep], wins)

    def save(self, folder: str | os.PathLike[str]) -> None:
        """Write ``evaluations.npz`` into ``folder``."""
        wins = {} if self.win_rates is None else {"win_rates": self.win_rates}
        arrays: dict[str, Any] = {"timesteps": self.timesteps, "results": self.results, "ep_lengths": self.ep_lengths}
        arrays |= wins
        np.savez(Path(folder) / EVALUATIONS_FILE, **arrays)


def read_evaluations(folder: str | os.PathLike[str]) -> Evaluations | None:
    """
    Read a run folder's ``evaluations.npz``.

    :param folder: The run folder.
    :return: The evaluations, or ``None`` when the run has none yet.
    :raises ValueError: The file is not in the ``EvalCallback`` format.
    """
    path = Path(folder) / EVALUATIONS_FILE
    if not path.is_file():
        return None
    try:
        with np.load(path) as archive:
            timesteps, results, lengths = (archive[name] for name in ("timesteps", "results", "ep_lengths"))
            # Only where every evaluation has one (a file written by a resume before win rates were kept has fewer).
            wins = archive["win_rates"] if len(archive.get("win_rates", ())) == len(timesteps) else None
    except (KeyError, ValueError, OSError) as error:
        raise ValueError(f"{path} is not an evaluations file (timesteps, results, ep_lengths): {error}") from error
    if results.ndim != 2 or results.shape[0] != timesteps.shape[0]:
        raise ValueError(f"{path}: results must be [n_evals, n_episodes], got {results.shape} for {timesteps.shape}")
    wins = None if wins is None else wins.astype(np.float64)
    return Evaluations(timesteps.astype(np.int64), results.astype(np.float64), lengths.astype(np.int64), wins)


def read_progress(folder: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """
    Read the numeric columns of a run folder's ``progress.csv`` (empty cells become NaN).

    :param folder: The run folder.
    :return: Column name to float64 values, one per row.
    :raises FileNotFoundError: The run has no progress.csv.
    """
    path = Path(folder) / PROGRESS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{folder} has no {PROGRESS_FILE}")
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    columns: dict[str, np.ndarray] = {}
    for name in rows[0] if rows else []:
        try:
            columns[name] = np.array([float(row[name]) if row[name] else np.nan for row in rows])
        except ValueError:
            continue  # a text column
    return columns


def truncate_progress(folder: str | os.PathLike[str], timesteps: int) -> None:
    """
    Drop the rows of ``progress.csv`` logged after ``timesteps`` (what a resume from there replays).

    :param folder: The run folder (nothing happens without a progress.csv).
    :param timesteps: Keep rows whose ``time/total_timesteps`` is at most this (or empty).
    """
    path = Path(folder) / PROGRESS_FILE
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    if not lines:
        return
    header = next(csv.reader([lines[0]]))
    if TIMESTEPS_COLUMN not in header:
        return
    column = header.index(TIMESTEPS_COLUMN)
    kept = [lines[0]]
    for line in lines[1:]:
        cells = next(csv.reader([line]))
        value = cells[column] if column < len(cells) else ""
        if not value or float(value) <= timesteps:
            kept.append(line)
    path.write_text("".join(kept))


class AppendingCSVOutputFormat(CSVOutputFormat):
    """
    SB3's CSV writer continuing an existing file: the header and rows are kept, new rows go at the end,
    and new columns widen the whole file (as SB3 does within one run).

    :param filename: An existing CSV written by SB3's logger.
    """

    def __init__(self, filename: str | os.PathLike[str]) -> None:
        # Not super().__init__: it opens with "w+", which would truncate the file.
        self.file = open(filename, "r+")  # noqa: SIM115 (closed by close(), as in SB3)
        header = self.file.readline().rstrip("\n")
        self.keys: list[str] = header.split(",") if header else []
        self.separator = ","
        self.quotechar = '"'
        self.file.seek(0, os.SEEK_END)


def configure_run_logger(folder: str | os.PathLike[str], stdout: bool, append: bool) -> Logger:
    """
    SB3's logger for a run folder: ``progress.csv`` and TensorBoard events there, the tables on stdout if asked.

    :param folder: The run folder.
    :param stdout: Also print the logged figures as tables.
    :param append: Continue an existing ``progress.csv`` (a resumed run) instead of starting it anew.
    :return: The logger, for ``model.set_logger``.
    """
    folder = str(folder)
    csv_path = Path(folder) / PROGRESS_FILE
    appending = append and csv_path.is_file()
    csv_format = AppendingCSVOutputFormat(csv_path) if appending else CSVOutputFormat(str(csv_path))
    formats: list[KVWriter] = [csv_format, make_output_format("tensorboard", folder)]
    if stdout:
        formats.append(HumanOutputFormat(sys.stdout))
    return Logger(folder=folder, output_formats=formats)
