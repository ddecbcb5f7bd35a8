"""
What a results folder records about its runs' processes: ``runs.csv`` (one row per ``marl train`` process:
wall-clock, CPU time, peak memory, steps trained, exit status, whether it flushed subnormal floats) and
``summary.json`` (the grid's wall-clock over all invocations of ``marl bench``).
"""

from __future__ import annotations

import csv
import datetime
import fcntl
import io
import json
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from marl.bench.plan import Plan, RunSpec
from sb3_ctx.common.files import write_atomically

RUNS_FILE = "runs.csv"
SUMMARY_FILE = "summary.json"
#: Held while ``runs.csv`` or ``summary.json`` is written, by any harness process on the folder.
RECORDS_LOCK_FILE = ".records.lock"
RUNS_COLUMNS = (
    "run_id",
    "algo",
    "prompt",
    "task",
    "seed",
    "action",
    "start_step",
    "end_step",
    "returncode",
    "wall_s",
    "cpu_s",
    "peak_rss_mb",
    "started_at",
    "jobs",
    "flush_denormals",
    "copied_from",  # the source of a run copied in by ``marl bench --reuse`` (empty for runs trained here)
)


@dataclass
class Attempt:
    """
    One ``marl train`` process of a run (a run interrupted and resumed has several).

    :param spec: The run.
    :param action: ``"new"`` or ``"resume"``.
    :param start_step: Steps done when it started.
    :param started_at: ISO time it started.
    :param end_step: Steps done when it ended (the budget, or its newest checkpoint's).
    :param returncode: Exit status (130: interrupted).
    :param wall_s: Wall-clock seconds of the process.
    :param cpu_s: CPU seconds (user + system) of the process, which other load on the machine does not inflate.
    :param peak_rss_mb: The process's peak resident memory, MiB.
    :param flush_denormals: Whether it ran with ``--flush-denormals``.
    """

    spec: RunSpec
    action: str
    start_step: int
    started_at: str
    end_step: int = 0
    returncode: int | None = None
    wall_s: float = 0.0
    cpu_s: float = 0.0
    peak_rss_mb: float = 0.0
    flush_denormals: bool = False

    def row(self, jobs: int) -> dict[str, Any]:
        """:return: Its ``runs.csv`` row."""
        spec = self.spec
        return {
            "run_id": spec.run_id,
            "algo": spec.algo,
            "prompt": spec.prompt,
            "task": spec.task,
            "seed": spec.seed,
            "action": self.action,
            "start_step": self.start_step,
            "end_step": self.end_step,
            "returncode": self.returncode,
            "wall_s": f"{self.wall_s:.2f}",
            "cpu_s": f"{self.cpu_s:.2f}",
            "peak_rss_mb": f"{self.peak_rss_mb:.0f}",
            "started_at": self.started_at,
            "jobs": jobs,
            "flush_denormals": int(self.flush_denormals),
        }


@contextmanager
def records_lock(results: Path) -> Iterator[None]:
    """Hold the folder's records lock (:data:`RECORDS_LOCK_FILE`) for the block."""
    with (results / RECORDS_LOCK_FILE).open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def append_run_row(results: Path, attempt: Attempt, jobs: int) -> None:
    """Append one attempt to ``runs.csv`` (:func:`append_run_rows`)."""
    append_run_rows(results, [attempt.row(jobs)])


def append_run_rows(results: Path, new_rows: Sequence[dict[str, Any]]) -> None:
    """
    Append rows to ``runs.csv`` (with the header when the file is new). A file written before some of
    :data:`RUNS_COLUMNS` existed is first rewritten with them (empty in its older rows); columns it has that are
    no longer written stay, empty in the new rows.
    """
    path = results / RUNS_FILE
    with records_lock(results):
        columns: list[str] = []
        rows: list[dict[str, str]] = []
        if path.is_file():
            with path.open(newline="") as file:
                reader = csv.DictReader(file)
                columns, rows = list(reader.fieldnames or []), list(reader)
        missing = [column for column in RUNS_COLUMNS if column not in columns]
        if missing:  # a new file, or one from before some columns existed
            columns += missing

            def rewrite(handle: Any) -> None:
                text = io.TextIOWrapper(handle, newline="")
                writer = csv.DictWriter(text, fieldnames=columns, restval="")
                writer.writeheader()
                writer.writerows(rows)
                text.flush()
                text.detach()

            write_atomically(path, rewrite)
        with path.open("a", newline="") as file:
            csv.DictWriter(file, fieldnames=columns, extrasaction="ignore", restval="").writerows(new_rows)


def read_run_rows(results: str | os.PathLike[str]) -> list[dict[str, str]]:
    """:return: The rows of a results folder's ``runs.csv`` (none when it has none)."""
    path = Path(results) / RUNS_FILE
    if not path.is_file():
        return []
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def now() -> str:
    """:return: The local time, ISO 8601 to the second (as runs.csv and summary.json write it)."""
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


@dataclass
class GridSummary:
    """
    The grid's wall-clock over all invocations of the harness, kept in ``summary.json``.

    :param profile: Profile name.
    :param budget: Steps per run.
    :param runs_planned: Runs in the plan.
    :param runs_complete: Runs complete after the latest invocation.
    :param invocations: One mapping per invocation that launched runs (start, process id, wall-clock, jobs,
        counts), in the order they started.
    """

    profile: str
    budget: int
    runs_planned: int
    runs_complete: int = 0
    invocations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def total_wall_s(self) -> float:
        """:return: Wall-clock seconds summed over the invocations."""
        return float(sum(inv["wall_s"] for inv in self.invocations))

    def save(self, results: Path) -> None:
        """
        Write ``summary.json``, merged with what other ``marl bench`` processes on the same folder wrote since this
        one loaded it: under a lock, the file is read again and, of the two records of each invocation (one per
        ``started_at`` and ``pid``), the one with the longer wall-clock is kept.
        """
        path = results / SUMMARY_FILE
        with records_lock(results):
            on_disk = json.loads(path.read_text()).get("invocations", []) if path.is_file() else []
            newest: dict[tuple[Any, Any], dict[str, Any]] = {}
            for invocation in [*on_disk, *self.invocations]:
                key = (invocation["started_at"], invocation.get("pid"))
                if key not in newest or invocation["wall_s"] >= newest[key]["wall_s"]:
                    newest[key] = invocation
            self.invocations = sorted(newest.values(), key=lambda invocation: invocation["started_at"])
            data = {**asdict(self), "total_wall_s": round(self.total_wall_s, 2)}
            write_atomically(path, lambda file: file.write((json.dumps(data, indent=1) + "\n").encode()))

    @classmethod
    def load(cls, results: Path, plan: Plan) -> GridSummary:
        """:return: The folder's summary, or a new one for this plan."""
        path = results / SUMMARY_FILE
        summary = cls(plan.profile.name, plan.profile.budget, len(plan.runs))
        if path.is_file():
            summary.invocations = json.loads(path.read_text()).get("invocations", [])
        return summary
