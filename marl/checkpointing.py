"""
Checkpoints of a run folder (``checkpoints/``) for an exact ``marl train --resume``: the resume points (model,
replay buffer, training state), saving them at loop boundaries and on Ctrl-C, the disk check before each, and
finding the newest one.

Models are ``rl_model_<steps>_steps.zip`` and replay buffers ``rl_model_replay_buffer_<steps>_steps.pkl``
(SB3's ``CheckpointCallback`` names); beside the buffer, the training state of an exact resume,
``rl_model_training_state_<steps>_steps.pkl`` (see :class:`RunCheckpointCallback`).
"""

from __future__ import annotations

import copy
import errno
import os
import re
import shutil
import signal
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from sb3_ctx.common.resume import set_global_rng_state

#: Free disk a resume point leaves beside its replay buffer (it is skipped where there is not room for both).
DISK_RESERVE_BYTES = 512 * 2**20
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PREFIX = "rl_model"

_MODEL_CHECKPOINT = re.compile(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip")
_BUFFER_CHECKPOINT = re.compile(rf"{CHECKPOINT_PREFIX}_replay_buffer_(\d+)_steps\.pkl")
_TRAINING_STATE_CHECKPOINT = re.compile(rf"{CHECKPOINT_PREFIX}_training_state_(\d+)_steps\.pkl")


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
    "evaluations_win_rates",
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
