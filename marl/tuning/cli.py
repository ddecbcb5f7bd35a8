"""
``marl tune``: an Optuna search (TPE sampler, median pruner on the evaluations, seeded) over a learner's main
hyperparameters and, for prompted runs, ``prompt_config``, as rl-baselines3-zoo's ``-optimize`` does for SB3.

::

    marl tune --algo qmix --env spread-3 --prompt tree --n-trials 50 -n 50000 -f tune/qmix_tree_spread3 --jobs 2
    marl tune ... --backend ray --ray-address auto --storage postgresql://...   # trials as Ray tasks
    marl train --algo qmix --env spread-3 --prompt tree --conf tune/qmix_tree_spread3/best.yml

Running the same command again continues the stored study up to ``--n-trials`` finished trials.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from marl.bench.backends import BACKENDS, run_tasks
from marl.experiment import run_hyperparameters
from marl.registry import ALGOS, PROMPTS
from marl.zoo_config import conf_file, conf_name, default_conf_path

DEFAULT_TUNE_EVAL_FREQ = 5000
DEFAULT_TUNE_JOBS = 1


def add_tune_parser(commands: argparse._SubParsersAction, int_at_least: Callable[[int], Callable[[str], int]]) -> None:
    """
    Add ``marl tune`` to the ``marl`` parser.

    :param commands: The ``marl`` subparsers.
    :param int_at_least: The argument type factory of ``marl``'s integer flags.
    """
    tune = commands.add_parser("tune", help="search hyperparameters with Optuna into a tuning folder")
    tune.set_defaults(handler=tune_command)
    tune.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm")
    tune.add_argument("--env", required=True, help="task id, e.g. spread-3 (drqn: spread-1, tag-1)")
    tune.add_argument(
        "--prompt", choices=list(PROMPTS), default="none", help="prompt kind (default: none); also searched if prompted"
    )
    tune.add_argument("--n-trials", type=int_at_least(1), required=True, help="finished trials the study should hold")
    tune.add_argument("-n", "--n-timesteps", type=int_at_least(1), help="env steps per trial (default: the config's)")
    tune.add_argument("-f", "--log-folder", required=True, help="tuning folder: the study, trial runs and best.yml")
    tune.add_argument("--conf", help="zoo config of the unsearched values (default: zoo_configs/<algo>.yml)")
    tune.add_argument("--seed", type=int_at_least(0), default=0, help="seed of every trial and the sampler (0)")
    tune.add_argument(
        "--eval-freq", type=int_at_least(1), default=DEFAULT_TUNE_EVAL_FREQ, help="env steps between evaluations"
    )
    tune.add_argument("--eval-episodes", type=int_at_least(1), default=20, help="episodes per evaluation (20)")
    tune.add_argument("--jobs", type=int_at_least(1), default=DEFAULT_TUNE_JOBS, help="trials at once (1)")
    tune.add_argument("--backend", choices=BACKENDS, default=BACKENDS[0], help="where trials run (local processes)")
    tune.add_argument("--ray-address", help="address of a Ray cluster (default: a local Ray instance)")
    tune.add_argument("--storage", help="Optuna storage URL (default: SQLite study.db in the tuning folder)")


def split_trials(remaining: int, jobs: int) -> list[int]:
    """:return: How many trials each of at most ``jobs`` workers runs, ``remaining`` in all (none if 0)."""
    workers = min(jobs, remaining)
    return [remaining // workers + (i < remaining % workers) for i in range(workers)] if workers else []


def _worker_seed(seed: int, done: int, worker: int) -> int:
    """:return: A sampler seed for one worker of one invocation (distinct across workers and resumes)."""
    return int(np.random.SeedSequence([seed, done, worker]).generate_state(1)[0])


def tune_command(args: argparse.Namespace) -> int:
    """
    ``marl tune``: open (or continue) the study, run the missing trials on the chosen backend, write ``best.yml``.

    :param args: The parsed arguments.
    :return: The exit status.
    """
    try:
        import optuna  # noqa: F401  (an optional dependency)
    except ImportError as error:
        raise ValueError("marl tune needs Optuna: pip install 'sb3-ctx[ray]'") from error
    from optuna.trial import TrialState

    from marl.tuning.study import (  # Optuna's: only for this command
        BEST_FILE,
        TrialBatch,
        TuneSettings,
        finished_trials,
        open_study,
        run_trials,
        storage_url,
        write_best_entry,
    )

    conf = conf_file(args.conf) if args.conf is not None else default_conf_path(args.algo)
    _, conf_steps = run_hyperparameters(args.algo, args.env, args.prompt, conf, {})  # bad ids fail here
    n_timesteps = args.n_timesteps or conf_steps
    if n_timesteps is None:
        raise ValueError(f"{conf} gives no n_timesteps for {args.env}; pass -n")
    if args.eval_freq > n_timesteps:
        raise ValueError(f"--eval-freq {args.eval_freq} > -n {n_timesteps}: a trial would never be evaluated")
    settings = TuneSettings(
        algo=args.algo,
        env=args.env,
        prompt=args.prompt,
        n_timesteps=n_timesteps,
        seed=args.seed,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        conf=conf_name(conf, args.conf),
    )
    if args.ray_address is not None and args.backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    if args.ray_address is not None and args.storage is None:
        raise ValueError("--backend ray on a cluster needs --storage: a database URL every node reaches")
    folder = Path(args.log_folder)
    folder.mkdir(parents=True, exist_ok=True)
    url = storage_url(folder, args.storage)
    done = finished_trials(open_study(settings, url))
    shares = split_trials(max(args.n_trials - done, 0), args.jobs)
    # Each worker samples with its own seed, from the seed and the trials finished so far (a resumed study
    # does not redraw its first trials).
    batches = [
        TrialBatch(settings, str(folder), url, share, _worker_seed(args.seed, done, i))
        for i, share in enumerate(shares)
    ]
    print(f"marl tune: {done} of {args.n_trials} trials finished; {sum(shares)} to run on {len(shares)} worker(s)")
    try:
        for _ in run_tasks(run_trials, batches, backend=args.backend, jobs=args.jobs, ray_address=args.ray_address):
            pass
    finally:  # a failed or interrupted search still leaves the best of what finished
        study = open_study(settings, url)
        if any(trial.state == TrialState.COMPLETE for trial in study.get_trials(deepcopy=False)):
            write_best_entry(study, settings, folder)
    path = folder / BEST_FILE
    best = study.best_trial
    print(f"marl tune: best trial {best.number} of {finished_trials(study)}: {best.value:.3f}; wrote {path}")
    return 0
