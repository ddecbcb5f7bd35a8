"""
Copying complete runs in from other results folders (``marl bench --reuse DIR``) instead of training them again.

A screen's next stage often repeats the previous stage's best row as its main grid. A run is taken from another
folder only when that folder holds it complete and trained with this plan's settings, whatever its run id there:
its ``config.yml`` is checked as for a resume (a plain run ignores ``prompt_config``), and so are the
hyperparameters it trained with against those this plan's zoo config and ``--params`` resolve to (constructor
defaults filled in; a ``prompt_config`` field an older run does not record is an option added since, whose default
keeps the old behaviour). What a committed results set keeps of a run is copied (``config.yml``,
``progress.csv``, ``evaluations.npz``), and so are its ``runs.csv`` rows, under this plan's run id and with
``copied_from`` naming the source (the first one, for a run copied on from a copy), so that the report's costs
cover it.
"""

from __future__ import annotations

import fcntl
import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from marl.bench.plan import Plan, RunSpec, effective_hyperparameters, load_plan, resolved_hyperparameters
from marl.bench.records import append_run_rows, read_run_rows
from marl.bench.run_state import NEW, PROMPT_CONFIG, find_run_folder, inspect_run, is_complete, settings_mismatch
from marl.bench.runner import LOG_FILE, clear_run_folder
from marl.registry import PROMPT_NONE
from marl.run_folder import CONFIG_FILE, EVALUATIONS_FILE, PROGRESS_FILE, RunConfig, read_run_config

#: The files of a run that are copied (what a committed results set keeps).
COPIED_FILES = (CONFIG_FILE, PROGRESS_FILE, EVALUATIONS_FILE)


@dataclass(frozen=True)
class Source:
    """
    A complete run of another results folder that trains as a run of this plan.

    :param results: That results folder, as named on the command line.
    :param run_id: The run's id there.
    :param folder: Its ``marl`` run folder.
    """

    results: Path
    run_id: str
    folder: Path

    @property
    def label(self) -> str:
        """:return: ``<results folder as named>:<run id>``, what ``runs.csv``'s ``copied_from`` holds."""
        return f"{self.results.as_posix()}:{self.run_id}"


def hyperparameters_mismatch(spec: RunSpec, config: RunConfig) -> str | None:
    """
    :param spec: A run of this plan.
    :param config: What a ``marl`` run folder's ``config.yml`` holds.
    :return: ``None`` when the run trained with the hyperparameters ``spec`` resolves to, else the first that
        differs.
    """
    expected = resolved_hyperparameters(spec.algo, spec.prompt, spec.task, spec.params, spec.conf)
    found = config.hyperparameters
    # Compared as JSON, so that a tuple and the list YAML gave back are equal.
    expected, found = (_as_json(effective_hyperparameters(values, spec.algo)) for values in (expected, found))
    if spec.prompt == PROMPT_NONE:
        expected.pop(PROMPT_CONFIG, None)
        found.pop(PROMPT_CONFIG, None)
    else:
        recorded = found.get(PROMPT_CONFIG) or {}
        expected[PROMPT_CONFIG] = {k: v for k, v in (expected.get(PROMPT_CONFIG) or {}).items() if k in recorded}
    for name in sorted(set(expected) | set(found)):
        if expected.get(name) != found.get(name):
            return f"{name}: trained with {found.get(name)!r}, this plan resolves to {expected.get(name)!r}"
    return None


def _as_json(values: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(values, default=str))


def find_source(spec: RunSpec, sources: Sequence[tuple[Path, Plan]]) -> Source | None:
    """
    :param spec: A run of this plan.
    :param sources: Other results folders with their plans (:func:`load_sources`), searched in order.
    :return: The first complete run among them trained with ``spec``'s settings, or ``None``.
    """
    for results, plan in sources:
        for candidate in plan.runs:
            if (candidate.algo, candidate.task, candidate.seed) != (spec.algo, spec.task, spec.seed):
                continue
            folder = find_run_folder(results / candidate.root, candidate.task)
            if folder is None:
                continue
            config = read_run_config(folder)
            if (
                settings_mismatch(spec, config) is None
                and is_complete(folder, spec.budget, spec.eval_freq)
                and hyperparameters_mismatch(spec, config) is None
            ):
                return Source(results, candidate.run_id, folder)
    return None


def load_sources(folders: Sequence[Path]) -> list[tuple[Path, Plan]]:
    """:return: Each results folder with its plan (``plan.json``), read once for every run searched."""
    return [(folder, load_plan(folder)) for folder in folders]


def copy_run(spec: RunSpec, source: Source, results: Path) -> bool:
    """
    Copy a run in: its files into ``spec``'s folder (a stale one, with no checkpoint, cleared first), its
    ``runs.csv`` rows (renamed to ``spec``'s id, with ``copied_from``) appended to this folder's; a source without
    rows gets one that trained no steps, naming it. Done under the run's lock (its ``train.log``, which a
    ``marl train`` of the run holds while it lives), and only if the run has still not started here.

    :param spec: The run of this plan.
    :param source: Where it comes from.
    :param results: This results folder.
    :return: Whether it was copied (not when another ``marl bench`` on this folder is training it or has).
    """
    root = results / spec.root
    root.mkdir(parents=True, exist_ok=True)
    with (root / LOG_FILE).open("ab") as log:
        try:
            fcntl.flock(log, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        state = inspect_run(spec, results)
        if state.action != NEW:
            return False
        if state.stale is not None:
            clear_run_folder(state.stale, keep=root / LOG_FILE)
        for name in COPIED_FILES:
            if (source.folder / name).is_file():
                shutil.copy2(source.folder / name, root / name)
        log.write(f"# copied from {source.label}\n".encode())
        rows: list[dict[str, Any]] = [row for row in read_run_rows(source.results) if row["run_id"] == source.run_id]
        if not rows:  # copied by hand into the source: what it cost is unknown
            rows = [{"algo": spec.algo, "prompt": spec.prompt, "task": spec.task, "seed": spec.seed}]
            rows[0] |= {"action": "copied", "start_step": 0, "end_step": 0}
        renamed = [
            {**row, "run_id": spec.run_id, "copied_from": row.get("copied_from") or source.label} for row in rows
        ]
        append_run_rows(results, renamed)
    return True
