"""
The layout of one training run's folder, and reading and writing what is in it.

``<log_root>/<algo>[_<prompt>]/<env>_<k>/`` holds ``config.yml`` (:class:`RunConfig`), ``progress.csv`` and
TensorBoard events (SB3's logger), ``evaluations.npz`` and ``best_model.zip`` (the evaluation callback),
``model.zip`` (the final model) and ``checkpoints/`` (models ``rl_model_<steps>_steps.zip`` and the replay
buffer ``rl_model_replay_buffer_<steps>_steps.pkl``, SB3's ``CheckpointCallback`` names, and beside the buffer
the training state of an exact resume, ``rl_model_training_state_<steps>_steps.pkl``: see
:class:`RunCheckpointCallback`).
"""

from __future__ import annotations

import copy
import csv
import errno
import os
import re
import shutil
import signal
import sys
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import CSVOutputFormat, HumanOutputFormat, KVWriter, Logger, make_output_format

from marl.algorithms import LEGACY_ENV_BACKEND
from marl.zoo_config import load_yaml_file
from sb3_ctx.common.resume import set_global_rng_state

CONFIG_FILE = "config.yml"
PROGRESS_FILE = "progress.csv"
EVALUATIONS_FILE = "evaluations.npz"
FINAL_MODEL_FILE = "model.zip"
BEST_MODEL_FILE = "best_model.zip"
#: Free disk a resume point leaves beside its replay buffer (it is skipped where there is not room for both).
DISK_RESERVE_BYTES = 512 * 2**20
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PREFIX = "rl_model"
#: The progress.csv column that orders rows in time (written by every dump of the multi-agent learners).
TIMESTEPS_COLUMN = "time/total_timesteps"
#: The progress.csv column of finished training episodes (in every row of a run, see EpisodeCountCallback).
EPISODES_COLUMN = "time/episodes"
PROMPT_NONE = "none"
#: The algorithms whose runs have an ``env_backend`` hyperparameter (the multi-agent learners).
ENV_BACKEND_ALGOS = ("qmix", "iql", "vdn")

_MODEL_CHECKPOINT = re.compile(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip")
_BUFFER_CHECKPOINT = re.compile(rf"{CHECKPOINT_PREFIX}_replay_buffer_(\d+)_steps\.pkl")
_TRAINING_STATE_CHECKPOINT = re.compile(rf"{CHECKPOINT_PREFIX}_training_state_(\d+)_steps\.pkl")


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
        return self.algo.upper() + ("" if self.prompt == PROMPT_NONE else f"+{self.prompt}")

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
        if config.algo in ENV_BACKEND_ALGOS and "env_backend" not in config.hyperparameters:
            config.hyperparameters = {**config.hyperparameters, "env_backend": LEGACY_ENV_BACKEND}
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


# ---- checkpoints -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Checkpoint:
    """
    One resumable checkpoint: the replay buffer with the training state that makes the resume exact, or (written
    before exact resume, or on a second Ctrl-C) with the model saved at the same step.

    :param timesteps: ``num_timesteps`` when it was saved.
    :param model: The model zip of that step (it may not exist when there is a training state: models are saved
        on the ``save_freq`` grid, training states at the loop boundary after it).
    :param replay_buffer: The replay buffer file.
    :param training_state: The training state file (:mod:`sb3_ctx.common.resume`), or ``None``.
    """

    timesteps: int
    model: Path
    replay_buffer: Path
    training_state: Path | None = None


def checkpoint_paths(folder: str | os.PathLike[str], timesteps: int) -> tuple[Path, Path]:
    """:return: The model and replay buffer paths of a checkpoint at ``timesteps`` (SB3's names)."""
    directory = Path(folder) / CHECKPOINT_DIR
    return (
        directory / f"{CHECKPOINT_PREFIX}_{timesteps}_steps.zip",
        directory / f"{CHECKPOINT_PREFIX}_replay_buffer_{timesteps}_steps.pkl",
    )


def training_state_path(folder: str | os.PathLike[str], timesteps: int) -> Path:
    """:return: The training state path of a checkpoint at ``timesteps``."""
    return Path(folder) / CHECKPOINT_DIR / f"{CHECKPOINT_PREFIX}_training_state_{timesteps}_steps.pkl"


def _checkpoint_steps(directory: Path, pattern: re.Pattern[str]) -> set[int]:
    if not directory.is_dir():
        return set()
    return {int(match.group(1)) for path in directory.iterdir() if (match := pattern.fullmatch(path.name))}


def model_checkpoints(folder: str | os.PathLike[str]) -> list[tuple[int, Path]]:
    """:return: ``(timesteps, model zip)`` of every saved checkpoint model, oldest first."""
    steps = _checkpoint_steps(Path(folder) / CHECKPOINT_DIR, _MODEL_CHECKPOINT)
    return [(t, checkpoint_paths(folder, t)[0]) for t in sorted(steps)]


def latest_checkpoint(folder: str | os.PathLike[str]) -> Checkpoint | None:
    """
    The newest checkpoint that can be resumed: a replay buffer with the training state (exact) or the model
    (approximate) saved at the same step.

    :param folder: The run folder.
    :return: The checkpoint (its ``training_state`` ``None`` for an approximate one), or ``None`` when there is none.
    """
    directory = Path(folder) / CHECKPOINT_DIR
    states = _checkpoint_steps(directory, _TRAINING_STATE_CHECKPOINT)
    resumable = (_checkpoint_steps(directory, _MODEL_CHECKPOINT) | states) & _checkpoint_steps(
        directory, _BUFFER_CHECKPOINT
    )
    if not resumable:
        return None
    steps = max(resumable)
    state = training_state_path(folder, steps) if steps in states else None
    return Checkpoint(steps, *checkpoint_paths(folder, steps), training_state=state)


#: The evaluation callbacks' attributes that a checkpoint keeps (``MultiAgentEvalCallback`` and SB3's
#: ``EvalCallback``): the evaluations so far and the best mean return, which decides the next ``best_model.zip``.
EVALUATION_STATE = (
    "evaluations_timesteps",
    "evaluations_results",
    "evaluations_length",
    "evaluations_successes",
    "_is_success_buffer",
    "best_mean_reward",
    "last_mean_reward",
)


def callback_state(callback: BaseCallback) -> dict[str, Any]:
    """:return: A copy of the :data:`EVALUATION_STATE` attributes ``callback`` has."""
    return {name: copy.deepcopy(getattr(callback, name)) for name in EVALUATION_STATE if hasattr(callback, name)}


def restore_callback_state(callback: BaseCallback, state: dict[str, Any]) -> None:
    """Set what :func:`callback_state` returned back on ``callback``."""
    for name, value in state.items():
        setattr(callback, name, copy.deepcopy(value))


class RunCheckpointCallback(BaseCallback):
    """
    Checkpoints into ``<run>/checkpoints`` for an exact ``marl train --resume``. Every ``save_freq`` calls the
    model is saved (``rl_model_<steps>_steps.zip``, the model that step's evaluation measures, as SB3's
    ``CheckpointCallback`` does) and a resume point falls due; it is written at the next loop boundary (the
    start of the next rollout, or the end of training), named by the steps played then: the training state,
    then the replay buffer (each atomically; the buffer completes it). Only the newest replay buffer and
    training state are kept: a full buffer is tens of MB, a model a few hundred kB.

    The training state (:class:`~sb3_ctx.common.resume.ResumableTraining`) is the model object itself, with
    its training envs (their generators and the episodes in progress), the exploration and batch-sampling
    generators, the optimiser, the unfinished episodes of the buffer and the prompter (tree, pool, predictor,
    switch); beside it the prompting lifecycle's state (``MCT2Callback``), the global generators (Python,
    NumPy, torch), and the state of the callbacks given to :meth:`track` (the evaluations so far and the best
    mean return). The episode count callback and the eval envs need nothing: the one reads the buffer, the
    others are re-seeded at every evaluation.

    Inside :meth:`deferring_interrupts`, Ctrl-C (SIGINT) also makes a resume point due (with the model, unless
    one was saved at that step), after which ``KeyboardInterrupt`` is raised; a second Ctrl-C interrupts at once.

    :param folder: The run folder.
    :param save_freq: Save every this many calls (vectorised steps).
    :param verbose: 2 prints every save.
    :param resumed_rng: The global generators of the training state a resumed run started from, restored when
        training starts (after every other object of the run has been made).
    """

    def __init__(
        self,
        folder: str | os.PathLike[str],
        save_freq: int,
        verbose: int = 0,
        resumed_rng: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(verbose)
        self.folder = Path(folder)
        self.save_freq = save_freq
        self.resumed_rng = resumed_rng
        #: Steps of the checkpoint saved on Ctrl-C, once it is.
        self.interrupted_at: int | None = None
        self._tracked: dict[str, BaseCallback] = {}
        self._due = False
        self._interrupt_requested = False

    def track(self, name: str, callback: BaseCallback) -> None:
        """Keep ``callback``'s :data:`EVALUATION_STATE` in every checkpoint, under ``name``."""
        self._tracked[name] = callback

    def _on_training_start(self) -> None:
        if self.resumed_rng is not None:
            set_global_rng_state(self.resumed_rng)
            self.resumed_rng = None

    def _on_step(self) -> bool:
        if self.save_freq > 0 and self.n_calls % self.save_freq == 0:
            self._save_model()
            self._due = True
        return True

    def _on_rollout_start(self) -> None:
        if self._due or self._interrupt_requested:
            self.save_resume_point()
        if self._interrupt_requested:
            self.interrupted_at = self.model.num_timesteps
            if not checkpoint_paths(self.folder, self.interrupted_at)[0].is_file():
                self._save_model()
            raise KeyboardInterrupt

    def _on_training_end(self) -> None:
        if self._due:
            self.save_resume_point()

    def _save_model(self) -> None:
        model_path = checkpoint_paths(self.folder, self.model.num_timesteps)[0]
        self.model.save(model_path)
        if self.verbose >= 2:
            print(f"Saving model checkpoint to {model_path}")

    def save_resume_point(self) -> None:
        """
        Write the training state and the replay buffer now (at a loop boundary); delete the older ones.

        Where the disk lacks room for the buffer (its size when full and :data:`DISK_RESERVE_BYTES`), or fills while
        it is written, this resume point is skipped with a warning and training goes on: the older one stays.
        """
        steps = self.model.num_timesteps
        self._due = False
        needed = self.model.episode_storage.nbytes + DISK_RESERVE_BYTES  # type: ignore[attr-defined]
        free = shutil.disk_usage(self.folder).free
        if free < needed:
            self._warn_skipped(steps, f"{free / 2**30:.1f} GiB free, {needed / 2**30:.1f} GiB needed")
            return
        callbacks = {name: callback_state(callback) for name, callback in self._tracked.items()}
        # The learners are ResumableTraining; SB3's callback typing only knows BaseAlgorithm.
        state_path = training_state_path(self.folder, steps)
        try:
            self.model.save_training_state(state_path, {"callbacks": callbacks})  # type: ignore[attr-defined]
            self.model.save_replay_buffer(checkpoint_paths(self.folder, steps)[1])  # type: ignore[attr-defined]
        except OSError as error:
            if error.errno != errno.ENOSPC:
                raise
            state_path.unlink(missing_ok=True)  # without its buffer it resumes nothing
            self._warn_skipped(steps, str(error))
            return
        prune_replay_buffers(self.folder, keep=steps)

    def _warn_skipped(self, steps: int, reason: str) -> None:
        older = latest_checkpoint(self.folder)
        fallback = f"the newest is at step {older.timesteps}" if older is not None else "there is none"
        warnings.warn(
            f"No resume point at step {steps} in {self.folder} (disk: {reason}); {fallback}. Training goes on.",
            stacklevel=2,
        )

    @contextmanager
    def deferring_interrupts(self) -> Iterator[None]:
        """Within: the first SIGINT makes a checkpoint due at the next loop boundary instead of interrupting."""
        if threading.current_thread() is not threading.main_thread():
            yield  # signal handlers can only be set from the main thread
            return
        previous = signal.getsignal(signal.SIGINT)

        def request_checkpoint(signum: int, frame: Any) -> None:
            self._interrupt_requested = True
            signal.signal(signal.SIGINT, previous)

        signal.signal(signal.SIGINT, request_checkpoint)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)


def prune_replay_buffers(folder: str | os.PathLike[str], keep: int | None) -> int:
    """
    Delete the run's checkpointed replay buffers and training states except those saved at ``keep`` steps.
    The checkpointed models stay.

    :param folder: The run folder.
    :param keep: Timesteps of the checkpoint to keep; ``None``: delete them all (a complete run needs none).
    :return: Bytes freed.
    """
    directory = Path(folder) / CHECKPOINT_DIR
    files = [checkpoint_paths(folder, steps)[1] for steps in _checkpoint_steps(directory, _BUFFER_CHECKPOINT)]
    files += [training_state_path(folder, steps) for steps in _checkpoint_steps(directory, _TRAINING_STATE_CHECKPOINT)]
    kept = set() if keep is None else {checkpoint_paths(folder, keep)[1], training_state_path(folder, keep)}
    freed = 0
    for path in files:
        if path in kept:
            continue
        try:
            size = path.stat().st_size
            path.unlink()
        except FileNotFoundError:  # removed meanwhile
            continue
        freed += size
    return freed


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
    """

    timesteps: np.ndarray
    results: np.ndarray
    ep_lengths: np.ndarray

    def up_to(self, timesteps: int) -> Evaluations:
        """:return: The evaluations run at or before ``timesteps``."""
        keep = self.timesteps <= timesteps
        return Evaluations(self.timesteps[keep], self.results[keep], self.ep_lengths[keep])

    def save(self, folder: str | os.PathLike[str]) -> None:
        """Write ``evaluations.npz`` into ``folder``."""
        np.savez(
            Path(folder) / EVALUATIONS_FILE, timesteps=self.timesteps, results=self.results, ep_lengths=self.ep_lengths
        )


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
    except (KeyError, ValueError, OSError) as error:
        raise ValueError(f"{path} is not an evaluations file (timesteps, results, ep_lengths): {error}") from error
    if results.ndim != 2 or results.shape[0] != timesteps.shape[0]:
        raise ValueError(f"{path}: results must be [n_evals, n_episodes], got {results.shape} for {timesteps.shape}")
    return Evaluations(timesteps.astype(np.int64), results.astype(np.float64), lengths.astype(np.int64))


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
