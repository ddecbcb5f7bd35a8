"""
Copying complete runs in from other results folders (``marl bench --reuse DIR``) instead of training them again.

A screen's next stage often repeats the previous stage's best row as its main grid. A run is taken from another
folder only when that folder holds it complete and trained with exactly this plan's settings (its ``config.yml``
checked as for a resume; a plain run ignores ``prompt_config``), whatever its run id there. What a committed
results set keeps of a run is copied (``config.yml``, ``progress.csv``, ``evaluations.npz``), and so are its
``runs.csv`` rows, under this plan's run id and with ``copied_from`` naming the source (the first one, for a run
copied on from a copy), so that the report's costs cover it.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from marl.bench.plan import RunSpec, load_plan
from marl.bench.records import append_run_rows, read_run_rows
from marl.bench.run_state import find_run_folder, is_complete, settings_mismatch
from marl.run_folder import CONFIG_FILE, EVALUATIONS_FILE, PROGRESS_FILE

#: The files of a run that are copied (what a committed results set keeps).
COPIED_FILES = (CONFIG_FILE, PROGRESS_FILE, EVALUATIONS_FILE)


@dataclass(frozen=True)
class Source:
    """
    A complete run of another results folder that trains as a run of this plan.

    :param results: That results folder, as the user named it.
    :param run_id: The run's id there.
    :param folder: Its ``marl`` run folder.
    """

    results: Path
    run_id: str
    folder: Path

    @property
    def label(self) -> str:
        """:return: ``<results folder>:<run id>``, what ``runs.csv``'s ``copied_from`` holds."""
        return f"{self.results.as_posix()}:{self.run_id}"


def find_source(spec: RunSpec, sources: Sequence[Path]) -> Source | None:
    """
    :param spec: A run of this plan.
    :param sources: Other results folders, searched in order (each with its ``plan.json``).
    :return: The first complete run among them trained with ``spec``'s settings, or ``None``.
    """
    for results in sources:
        for candidate in load_plan(results).runs:
            if (candidate.algo, candidate.task, candidate.seed) != (spec.algo, spec.task, spec.seed):
                continue
            folder = find_run_folder(results / candidate.root, candidate.task)
            if (
                folder is not None
                and settings_mismatch(spec, folder) is None
                and is_complete(folder, spec.budget, spec.eval_freq)
            ):
                return Source(results, candidate.run_id, folder)
    return None


def copy_run(spec: RunSpec, source: Source, results: Path) -> None:
    """
    Copy a run in: its files into ``spec``'s folder, its ``runs.csv`` rows (renamed to ``spec``'s id, with
    ``copied_from``) appended to this folder's.

    :param spec: The run of this plan.
    :param source: Where it comes from.
    :param results: This results folder (``spec``'s folder there must not hold a run yet).
    """
    target = results / spec.root
    target.mkdir(parents=True, exist_ok=True)
    for name in COPIED_FILES:
        if (source.folder / name).is_file():
            shutil.copy2(source.folder / name, target / name)
    rows = [
        {**row, "run_id": spec.run_id, "copied_from": row.get("copied_from") or source.label}
        for row in read_run_rows(source.results)
        if row["run_id"] == source.run_id
    ]
    append_run_rows(results, rows)
