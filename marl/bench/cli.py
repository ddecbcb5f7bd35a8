"""
``marl bench`` (run an experiment grid from a profile) and ``marl report`` (its report), registered on the
``marl`` command line by :func:`add_commands`.

::

    marl bench --profile quick --results results/quick --jobs 2
    marl bench --profile quick --results results/quick --dry-run
    marl bench --profile smoke --dry-run                                   # the runs of a profile
    marl bench --profile quick --results results/try --only spread-3 --budget 5000
    marl bench --profile paper --results results/paper --backend ray --ray-address auto
    marl bench --profile scaling-screen-2 --results results/scaling-screen-2 --reuse results/scaling-screen  # copy in
    marl report results/quick  # results/quick/report.md, its figures beside it
    marl report results/quick --out with_costs/report.md --scaling results/scaling  # + benchmarks/scaling.py

The results folder gets ``plan.json`` (the expanded grid, what ``marl report`` reads), ``runs.csv`` (one row
per process), ``summary.json`` (the grid's wall-clock over all invocations) and ``raw/``, the run folders (a
results set commits each run's ``config.yml``, ``evaluations.npz`` and ``progress.csv``, what the report
reads; models, checkpoints and logs stay local). With ``--backend ray`` on a cluster, every node needs this
project at the same path and the results folder on shared storage.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marl.bench.backends import BACKENDS, init_ray
from marl.bench.plan import RunSpec, expand, select_runs, write_plan
from marl.bench.profile import load_profile
from marl.bench.records import SUMMARY_FILE, Attempt, GridSummary, now
from marl.bench.reuse import Source, copy_run, find_source, load_sources
from marl.bench.run_state import COMPLETE, NEW, RESUME, RunState, inspect_runs
from marl.bench.runner import INTERRUPTED, run_grid, steps_done

#: What ``--dry-run`` without ``--results`` shows as the results folder in the commands it lists.
DRY_RUN_RESULTS = "RESULTS"


def add_commands(commands: argparse._SubParsersAction) -> None:
    """
    Add ``bench`` and ``report`` to the ``marl`` subcommands, each with its handler (``args.handler(args)``).

    :param commands: The ``marl`` parser's subparsers action.
    """
    bench = commands.add_parser("bench", help="run an experiment grid from a profile")
    bench.set_defaults(handler=bench_command)
    bench.add_argument("--profile", required=True, help="profile name (zoo_configs/profiles/<name>.yml) or path")
    bench.add_argument(
        "--results", help="results folder (plan.json, runs.csv, summary.json, raw/); --dry-run: optional"
    )
    bench.add_argument("--jobs", type=int, help="runs side by side (default: local 1, ray one per CPU of the cluster)")
    bench.add_argument("--backend", choices=BACKENDS, default="local", help="local processes or Ray tasks")
    bench.add_argument("--ray-address", help="Ray cluster to run on (default: start a local Ray instance)")
    bench.add_argument("--dry-run", action="store_true", help="list the runs and what would happen to each")
    bench.add_argument("--only", nargs="+", default=(), metavar="TEXT", help="runs whose id contains any TEXT")
    bench.add_argument("--no-ablations", action="store_true", help="only the main grid")
    bench.add_argument(
        "--reuse",
        nargs="+",
        default=(),
        metavar="DIR",
        help="copy in complete runs of these results folders that have this plan's settings instead of training them",
    )
    bench.add_argument("--budget", type=int, help="override the profile's steps per run (use a fresh --results)")
    bench.add_argument(
        "--flush-denormals",
        action="store_true",
        dest="runs_flush_denormals",  # for the runs' processes, not this one (the marl command's own flag)
        help="start every marl train with --flush-denormals (recorded per process in runs.csv)",
    )
    bench.add_argument(
        "--keep-replays",
        action="store_true",
        help="keep a complete run's last replay buffer and training state (default: delete them; models stay)",
    )

    report = commands.add_parser("report", help="write the report of a marl bench results folder")
    report.set_defaults(handler=report_command)
    report.add_argument("results", metavar="DIR", help="results folder of marl bench")
    report.add_argument("--out", help="markdown file (default: DIR/report.md); figures go next to it")
    report.add_argument("--partial", action="store_true", help="also use runs that have not finished")
    report.add_argument("--scaling", help="include a benchmarks/scaling.py output folder (e.g. results/scaling)")


def bench_command(args: argparse.Namespace) -> int:
    """
    Expand a profile, then run (or, with ``--dry-run``, list) what is not complete yet.

    :param args: The ``marl bench`` arguments.
    :return: Exit status: 0 when every selected run is complete, 1 when some failed, 130 when interrupted.
    """
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    if args.ray_address is not None and args.backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    profile = load_profile(args.profile)
    if args.budget is not None:
        profile = profile.with_budget(args.budget)
    if args.results is None and not args.dry_run:
        raise ValueError("marl bench needs --results DIR (only --dry-run goes without: it lists every run as new)")
    plan = expand(profile)
    results = Path(args.results).resolve() if args.results is not None else Path(DRY_RUN_RESULTS)
    selected = select_runs(plan, args.only, ablations=not args.no_ablations)
    if not selected:
        raise ValueError(f"--only {' '.join(args.only)} matches no run of profile {profile.name!r}")
    states = (
        inspect_runs(selected, results) if args.results is not None else [(spec, RunState(NEW)) for spec in selected]
    )
    copies = _copies(states, args.reuse, results)
    if not args.dry_run:
        write_plan(plan, results)
        for spec, _ in states:
            if spec.run_id in copies:
                if copy_run(spec, copies[spec.run_id], results):
                    print(f"copied: {spec.run_id} from {copies[spec.run_id].label}")
                else:  # another marl bench on this folder has started it meanwhile
                    del copies[spec.run_id]
    todo = [spec for spec, state in states if state.action != COMPLETE and spec.run_id not in copies]
    jobs = args.jobs or 1
    if args.backend == "ray" and todo and not args.dry_run:
        try:
            jobs = init_ray(args.ray_address, args.jobs)
        except ImportError as error:
            print(f"marl: error: {error}", file=sys.stderr)
            return 1
    print(
        f"profile {profile.name}: {len(plan.runs)} runs planned, {len(selected)} selected, "
        f"{len(selected) - len(todo) - len(copies)} complete, "
        + (f"{len(copies)} copied in, " if args.reuse else "")
        + f"{len(todo)} to run with --jobs {args.jobs or jobs}"
        + (f" on {args.backend}" if args.backend != "local" else "")
    )
    if args.dry_run:
        for spec, state in states:
            if spec.run_id in copies:
                print(f"  {'copy':8s} {spec.run_id} (from {copies[spec.run_id].label})")
                continue
            note = f" from step {state.steps}" if state.action == RESUME else ""
            if state.stale is not None:
                note = f" (clears {state.stale}, which has no checkpoint)"
            print(f"  {state.action:8s} {spec.run_id}{note}")
            if state.action == NEW:
                flush = " --flush-denormals" if args.runs_flush_denormals else ""
                print(f"           python -m marl {' '.join(spec.train_args(results))} --num-threads 1{flush}")
        return 0
    summary = GridSummary.load(results, plan)
    invocation: dict[str, Any] = {"started_at": now(), "pid": os.getpid(), "jobs": jobs, "wall_s": 0.0}
    invocation |= {"launched": len(todo), "failed": 0} | ({"copied": len(copies)} if copies else {})
    invocation |= {"only": list(args.only), "cpus": os.cpu_count(), "load_at_start": round(os.getloadavg()[0], 2)}
    if args.backend != "local":
        invocation["backend"] = args.backend
    if args.runs_flush_denormals:
        invocation["flush_denormals"] = True
    if todo:  # summary.json records the invocations that launched runs; a copy-only one has no wall-clock
        summary.invocations.append(invocation)
    start = time.perf_counter()

    def record(attempt: Attempt | None = None) -> None:
        invocation["wall_s"] = round(time.perf_counter() - start, 2)
        if attempt is not None and attempt.returncode not in (0, INTERRUPTED):
            invocation["failed"] += 1
        summary.runs_complete = sum(steps_done(spec, results) >= spec.budget for spec in plan.runs)
        summary.save(results)

    status = 0
    try:
        attempts = run_grid(
            todo,
            results,
            jobs,
            args.backend,
            args.ray_address,
            on_finish=record,
            flush_denormals=args.runs_flush_denormals,
            keep_replays=args.keep_replays,
        )
        status = 1 if any(a.returncode != 0 for a in attempts) else 0
    except KeyboardInterrupt:
        status = INTERRUPTED
    record()
    print(
        f"grid {profile.name}: {summary.runs_complete}/{len(plan.runs)} runs complete; this invocation "
        f"{invocation['wall_s']:.0f} s, all invocations {summary.total_wall_s:.0f} s; "
        f"see {Path(args.results) / SUMMARY_FILE}"
    )
    return status


def _copies(states: list[tuple[RunSpec, RunState]], sources: Sequence[str], results: Path) -> dict[str, Source]:
    """
    :return: By run id, the runs not started here (new, or stale with no checkpoint) that ``--reuse``'s folders
        hold, with where each comes from.
    :raises ValueError: A source that is this results folder itself.
    """
    if not sources:
        return {}
    folders = [Path(source) for source in sources]
    for folder in folders:
        if folder.resolve() == results.resolve():
            raise ValueError(f"--reuse {folder} is the --results folder itself")
    plans = load_sources(folders)
    found = {spec.run_id: find_source(spec, plans) for spec, state in states if state.action == NEW}
    return {run_id: source for run_id, source in found.items() if source is not None}


def report_command(args: argparse.Namespace) -> int:
    """
    Write the report of a results folder: the markdown, its figures next to it and ``<results>/report.json``.

    :param args: The ``marl report`` arguments.
    :return: Exit status.
    """
    from marl.bench.report import MARKDOWN_FILE, REPORT_FILE, Report  # matplotlib: only for this command

    report = Report(Path(args.results), partial=args.partial)
    if not report.runs:
        raise ValueError(f"{args.results} has no {'evaluated' if args.partial else 'complete'} runs yet")
    out = Path(args.results) / MARKDOWN_FILE if args.out is None else Path(args.out)
    data = report.write(out, scaling=None if args.scaling is None else Path(args.scaling))
    print(f"wrote {out} and {Path(args.results) / REPORT_FILE} from {data['runs_used']} runs")
    return 0
