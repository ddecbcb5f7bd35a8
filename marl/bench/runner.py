"""
Running a grid: each run is one single-threaded ``python -m marl train`` process (``OMP_NUM_THREADS=1``,
``--num-threads 1``), started, resumed or skipped by :func:`train_run` on a worker of the chosen backend
(:mod:`marl.bench.backends`), which records one ``runs.csv`` row per process.
"""

from __future__ import annotations

import fcntl
import functools
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from marl.bench.backends import run_tasks
from marl.bench.plan import RunSpec
from marl.bench.records import Attempt, append_run_row, now
from marl.bench.run_state import COMPLETE, RESUME, find_run_folder, inspect_run, is_complete
from marl.checkpointing import latest_checkpoint, prune_replay_buffers

LOG_FILE = "train.log"
#: One thread per run: small networks, and ``--jobs`` runs share the cores.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
INTERRUPTED = 130  # 128 + SIGINT, the shell's (and marl train's) convention
STOP_GRACE_S = 120.0  # time an interrupted run gets to save its checkpoint
STATUS: dict[int | None, str] = {0: "done", INTERRUPTED: "interrupted"}
#: Seconds between reads of a running process's memory high-water mark.
MEMORY_POLL_S = 1.0


class RunKilled(RuntimeError):
    """A run's ``marl train`` process was killed (a signal other than the stop request): the Ray backend retries."""


def steps_done(spec: RunSpec, results: Path) -> int:
    """:return: The run's steps so far: the budget when complete, else its newest checkpoint's (0 without)."""
    folder = find_run_folder(results / spec.root, spec.task)
    if folder is None:
        return 0
    if is_complete(folder, spec.budget, spec.eval_freq):
        return spec.budget
    checkpoint = latest_checkpoint(folder)
    return 0 if checkpoint is None else checkpoint.timesteps


def shown_path(path: Path) -> Path:
    """:return: ``path`` relative to the current folder when it is below it (as a user names it), else as is."""
    try:
        return path.relative_to(Path.cwd())
    except ValueError:
        return path


def clear_run_folder(folder: Path, keep: Path) -> None:
    """Delete a run folder with no checkpoint, or (a run folder that is the run's root) all in it but ``keep``."""
    if keep.parent != folder:
        shutil.rmtree(folder)
        return
    for path in folder.iterdir():
        if path == keep:
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()


def train_run(
    spec: RunSpec, results: Path, raise_if_killed: bool = False, flush_denormals: bool = False
) -> Attempt | None:
    """
    Bring one run to its budget: once any earlier process of the run has ended, inspect its folder (so that a
    retried task resumes from the newest checkpoint, as a rerun of the grid does), then start or resume it as its
    own ``python -m marl train`` process, logging to ``train.log``, and wait for it. A ``KeyboardInterrupt``
    meanwhile (the backend's stop request) is passed on as SIGINT, on which ``marl train`` saves a checkpoint; it
    is killed after :data:`STOP_GRACE_S`.

    :param spec: The run.
    :param results: The results folder (absolute).
    :param raise_if_killed: Raise :class:`RunKilled` when the process dies of a signal (a Ray retry).
    :param flush_denormals: Run it with ``--flush-denormals`` (docs/performance.md, "Subnormal floats").
    :return: The process's attempt record, ``None`` when the run was complete already.
    """
    root = results / spec.root
    root.mkdir(parents=True, exist_ok=True)
    with (root / LOG_FILE).open("ab") as log:
        # marl train inherits the log and with it this lock, which it holds while it lives: a retry whose worker
        # died waits here for the orphaned run to end, then continues from where that one stopped.
        fcntl.flock(log, fcntl.LOCK_EX)
        state = inspect_run(spec, results)
        if state.action == COMPLETE:
            return None
        if state.stale is not None:
            clear_run_folder(state.stale, keep=root / LOG_FILE)  # no checkpoint: nothing in it can be continued
        args = ["train", "--resume", str(state.folder)] if state.action == RESUME else spec.train_args(results)
        command = [sys.executable, "-m", "marl", *args, "--num-threads", "1"]
        command += ["--flush-denormals"] if flush_denormals else []
        attempt = Attempt(spec, state.action, state.steps, now(), flush_denormals=flush_denormals)
        steps = f" from step {state.steps}" if state.steps else ""
        print(f"start: {spec.run_id} ({state.action}{steps}), log {shown_path(root / LOG_FILE)}", flush=True)
        start = time.perf_counter()
        # Its own session: a Ctrl-C in the terminal reaches the driver only, which stops each run once.
        process = subprocess.Popen(
            command,
            env={**os.environ, **SINGLE_THREAD_ENV},
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        log.write(f"# {attempt.started_at} pid {process.pid}: {' '.join(command)}\n".encode())
        log.flush()
        try:
            usage = wait_with_usage(process)
        except KeyboardInterrupt:
            process.send_signal(signal.SIGINT)
            usage = wait_with_usage(process, timeout=STOP_GRACE_S)
            if usage is None:
                process.kill()
                usage = wait_with_usage(process)
    assert usage is not None and process.returncode is not None  # waited without a timeout
    attempt.returncode = process.returncode
    attempt.wall_s, attempt.cpu_s, attempt.peak_rss_mb = time.perf_counter() - start, usage.cpu_s, usage.peak_rss_mb
    attempt.end_step = steps_done(spec, results)
    if raise_if_killed and attempt.returncode < 0 and attempt.returncode != -signal.SIGINT:
        raise RunKilled(f"{spec.run_id}: marl train was killed by signal {-attempt.returncode}")
    return attempt


def run_grid(
    todo: Sequence[RunSpec],
    results: Path,
    jobs: int,
    backend: str = "local",
    ray_address: str | None = None,
    on_finish: Callable[[Attempt], None] | None = None,
    echo: Callable[[str], None] = print,
    flush_denormals: bool = False,
    keep_replays: bool = False,
) -> list[Attempt]:
    """
    Run up to ``jobs`` runs side by side until all are done; Ctrl-C (or SIGTERM) stops every run cleanly (each
    saves a checkpoint) so that the next invocation resumes them.

    :param todo: Runs to start or resume.
    :param results: The results folder (absolute).
    :param jobs: Runs at once.
    :param backend: ``"local"`` or ``"ray"`` (see :func:`marl.bench.backends.run_tasks`).
    :param ray_address: Ray backend: the cluster; ``None``: a local Ray instance.
    :param on_finish: Called with each finished attempt (after its row is in ``runs.csv``).
    :param echo: Where progress lines go.
    :param flush_denormals: Run every ``marl train`` with ``--flush-denormals``.
    :param keep_replays: Keep a complete run's last resume point (replay buffer and training state, 7.8 GB at
        spread-50); by default it is deleted once the run is complete (its checkpointed models stay).
    :return: The attempts, in the order they finished.
    :raises KeyboardInterrupt: After the runs were stopped.
    """
    finished: list[Attempt] = []
    train = functools.partial(
        train_run, results=results, raise_if_killed=backend == "ray", flush_denormals=flush_denormals
    )
    tasks = run_tasks(train, todo, backend, jobs, ray_address, retry_exceptions=(RunKilled,))
    try:
        for _, attempt in tasks:
            if attempt is None:
                continue
            append_run_row(results, attempt, jobs)
            finished.append(attempt)
            log = shown_path(results / attempt.spec.root / LOG_FILE)
            status = STATUS.get(attempt.returncode, f"FAILED (exit {attempt.returncode}, see {log})")
            echo(
                f"[{len(finished)}/{len(todo)}] {status}: {attempt.spec.run_id} in {attempt.wall_s:.0f} s "
                f"(steps {attempt.start_step} -> {attempt.end_step})"
            )
            if attempt.end_step >= attempt.spec.budget and not keep_replays:
                _discard_resume_points(attempt.spec, results, echo)
            if on_finish is not None:
                on_finish(attempt)
    except KeyboardInterrupt:
        echo("interrupted: the runs were stopped; each saved a checkpoint to resume from")
        raise
    return finished


def _discard_resume_points(spec: RunSpec, results: Path, echo: Callable[[str], None]) -> None:
    folder = find_run_folder(results / spec.root, spec.task)
    freed = 0 if folder is None else prune_replay_buffers(folder, keep=None)
    if freed:
        echo(f"{spec.run_id}: complete; deleted its resume point ({freed / 2**20:.0f} MiB), kept its models")


@dataclass
class ProcessUsage:
    """
    What one finished process used.

    :param cpu_s: Its CPU seconds, user + system (its own, from ``os.wait4``).
    :param peak_rss_mb: Its peak resident memory in MiB: the kernel's high-water mark of its own address space
        (``VmHWM``), read every :data:`MEMORY_POLL_S` while it runs.
    """

    cpu_s: float
    peak_rss_mb: float


def wait_with_usage(process: subprocess.Popen, timeout: float | None = None) -> ProcessUsage | None:
    """
    Wait for ``process`` to end, reading its memory high-water mark while it runs, and reap it with ``os.wait4``.

    ``ru_maxrss`` alone would not do: a spawned child's counts the parent's memory at the fork (and
    ``RUSAGE_CHILDREN`` every child this worker ever waited for); ``VmHWM`` is the new program's own.

    :param process: A started process, not yet waited for.
    :param timeout: Seconds to wait at most; ``None``: until it ends.
    :return: Its usage (``process.returncode`` is then set), ``None`` if it was still running after ``timeout``.
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    peak_kb = 0
    while True:
        peak_kb = max(peak_kb, _memory_high_water_kb(process.pid))
        pid, status, usage = os.wait4(process.pid, os.WNOHANG)
        if pid == process.pid:
            process.returncode = os.waitstatus_to_exitcode(status)
            return ProcessUsage(usage.ru_utime + usage.ru_stime, peak_kb / 1024)
        if deadline is not None and time.monotonic() >= deadline:
            return None
        time.sleep(MEMORY_POLL_S if deadline is None else min(MEMORY_POLL_S, max(deadline - time.monotonic(), 0)))


def _memory_high_water_kb(pid: int) -> int:
    """:return: ``VmHWM`` of a running process in kB, 0 when it cannot be read (it has ended, or no ``/proc``)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0
