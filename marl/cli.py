"""
The ``marl`` command line, after rl-baselines3-zoo: ``marl train``, ``marl eval`` and ``marl plot``; experiment
grids with ``marl bench`` / ``marl report`` (``marl.bench``) and searches with ``marl tune`` (``marl.tuning``).

::

    marl train --algo qmix --env spread-3 --prompt tree --seed 0 -n 200000 -f logs/
    marl train --algo drqn --env spread-1 --prompt tree     # the single-agent learners (PromptedDRQN)
    marl train --resume logs/qmix_tree/spread-3_1
    marl eval logs/qmix_tree/spread-3_1 --episodes 100 --render episode.gif
    marl plot logs/qmix/spread-3_* logs/qmix_tree/spread-3_* -o curves.png
    marl bench --profile quick --results results/quick --jobs 2
    marl tune --algo qmix --env spread-3 --prompt tree --n-trials 20 -n 50000 -f tune/qmix_tree

Hyperparameters come from ``zoo_configs/<algo>.yml``, shipped with the package (``marl/zoo_configs``);
``--conf`` names another file. Bad input ends the command
with a non-zero exit status and one line ``marl: error: ...`` on stderr (2 for usage errors, 1 otherwise).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

import imageio.v3 as iio
import numpy as np
import torch as th

from marl.bench.cli import add_commands
from marl.callbacks import CONTROLLERS, EVAL_SEED_OFFSET
from marl.experiment import (
    DEFAULT_DEVICE,
    DEFAULT_EVAL_EPISODES,
    DEFAULT_EVAL_FREQ,
    DEFAULT_SAVE_FREQ,
    evaluate_run,
    load_model,
    model_path,
    parse_params,
    record_run_episode,
    resolve_run_config,
    resume_run,
    start_run,
)
from marl.plotting import X_AXES, expand_run_paths, group_curves, load_run_curve, plot_learning_curves, split_notes
from marl.reference_eval import REFERENCE_POLICIES, check_eval_form, evaluate_reference
from marl.registry import ALGOS, PROMPT_NONE, PROMPTS
from marl.run_folder import CONFIG_FILE, read_run_config
from marl.tuning.cli import add_tune_parser

DEFAULT_LOG_FOLDER = "logs"
# Measured on a shared 2-core machine: 273 env steps/s on one thread, 18 on two (spin-waiting threads).
DEFAULT_NUM_THREADS = 1
GIF_FRAME_MS = 100
#: ``marl train`` flags that define a run, which ``--resume`` takes from the run's config.yml instead.
RUN_FLAGS: tuple[str, ...] = ("algo", "env", "prompt", "seed", "n_timesteps", "log_folder", "run_folder", "conf")
RUN_FLAGS += ("params", "eval_freq", "eval_episodes", "save_freq", "n_envs")
#: ``marl train`` flags that are keyword arguments of :func:`~marl.experiment.resolve_run_config` by their name.
SETTING_FLAGS = ("prompt", "seed", "n_timesteps", "conf", "eval_freq", "eval_episodes", "save_freq", "n_envs", "device")
EXAMPLES = """examples:
  marl train --algo qmix --env spread-3 --prompt tree --seed 0 -n 200000 -f logs/
  marl train --algo drqn --env spread-1 --prompt pool --seed 0 -n 50000
  marl train --algo iql --env spread-3 --prompt pool --params lr:0.001 batch_size:64 prompt_config.n_routes:16
  marl train --resume logs/qmix_tree/spread-3_1
  marl eval logs/qmix_tree/spread-3_1 --episodes 100 --render episode.gif
  marl plot logs/qmix/spread-3_* logs/qmix_tree/spread-3_* -o curves.png
  marl bench --profile quick --results results/quick --jobs 2
  marl report results/quick --out docs/results.md
  marl tune --algo qmix --env spread-3 --prompt tree --n-trials 20 -n 50000 -f tune/qmix_tree"""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"marl: error: {message} (see {self.prog} --help)\n")


def _int_at_least(minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}")
        return value

    return parse


def _group_by_keys(text: str) -> tuple[str, ...]:
    keys = tuple(key.strip() for key in text.split(",") if key.strip())
    if not keys:
        raise argparse.ArgumentTypeError(f"must name keys such as algo,prompt, got {text!r}")
    return keys


def build_parser() -> argparse.ArgumentParser:
    """:return: The parser of ``marl train | eval | plot``."""
    parser = _Parser(
        prog="marl",
        description="Train, evaluate and plot IQL, VDN, QMIX and DRQN with contextual prompting.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="{train,eval,plot,bench,report,tune}")
    runtime = _Parser(add_help=False)
    runtime.add_argument("--device", help=f"torch device (train: {DEFAULT_DEVICE}; eval: the run's)")
    runtime.add_argument(
        "--num-threads",
        type=_int_at_least(0),
        default=DEFAULT_NUM_THREADS,
        help=f"torch CPU threads, 0: torch's default ({DEFAULT_NUM_THREADS}: the small networks run fastest on one)",
    )
    runtime.add_argument(
        "--flush-denormals",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="flush subnormal floats to zero on the CPU (torch.set_flush_denormal; see docs/performance.md)",
    )

    train = commands.add_parser("train", parents=[runtime], help="train a model into a new run folder")
    train.set_defaults(handler=train_command)
    train.add_argument("--algo", choices=list(ALGOS), help="algorithm")
    train.add_argument("--env", help="task id, e.g. spread-3, tag-3, reference-2 (drqn: spread-1, tag-1)")
    train.add_argument("--prompt", choices=PROMPTS, help=f"contextual prompting mode (default: {PROMPT_NONE})")
    train.add_argument("--seed", type=_int_at_least(0), help="seed (default: random, recorded in config.yml)")
    train.add_argument("-n", "--n-timesteps", type=_int_at_least(1), help="env steps (default: the zoo config's)")
    train.add_argument("-f", "--log-folder", help=f"root of the run folders (default: {DEFAULT_LOG_FOLDER})")
    train.add_argument("--run-folder", help="train into exactly this folder instead of a new one under -f")
    train.add_argument("--conf", help="zoo config file (default: zoo_configs/<algo>.yml)")
    train.add_argument(
        "--params",
        nargs="+",
        metavar="KEY:VALUE",
        help="hyperparameters over the zoo config, values in YAML (lr:0.001 prompt_config.sample_width:20)",
    )
    train.add_argument(
        "--eval-freq", type=_int_at_least(0), help=f"evaluate every this many env steps, 0: never ({DEFAULT_EVAL_FREQ})"
    )
    train.add_argument(
        "--eval-episodes", type=_int_at_least(1), help=f"episodes per evaluation ({DEFAULT_EVAL_EPISODES})"
    )
    train.add_argument(
        "--save-freq",
        type=_int_at_least(0),
        help=f"checkpoint every this many env steps, 0: never ({DEFAULT_SAVE_FREQ})",
    )
    train.add_argument("--n-envs", type=_int_at_least(1), help="episodes played side by side (default: the config's)")
    train.add_argument("--resume", metavar="FOLDER", help="continue an interrupted run from its last checkpoint")
    train.add_argument("--progress", action="store_true", help="show a progress bar")
    train.add_argument(
        "--verbose",
        type=_int_at_least(0),
        default=1,
        help="0: summary only, 1: evaluations (default), 2: logger tables",
    )

    evaluate_ = commands.add_parser("eval", parents=[runtime], help="evaluate a run's greedy or a reference policy")
    evaluate_.set_defaults(handler=eval_command)
    evaluate_.add_argument("folder", nargs="?", help="run folder (absent with --policy)")
    evaluate_.add_argument("--policy", choices=REFERENCE_POLICIES, help="evaluate a reference policy on --env instead")
    evaluate_.add_argument("--env", help="the task of --policy, e.g. spread-10")
    evaluate_.add_argument("--episodes", type=_int_at_least(1), default=100, help="episodes (default: 100)")
    evaluate_.add_argument(
        "--seed",
        type=_int_at_least(0),
        help=f"seed of the eval envs (default: the run's seed + {EVAL_SEED_OFFSET}; {EVAL_SEED_OFFSET} for --policy)",
    )
    evaluate_.add_argument("--render", metavar="OUT.gif", help="write a GIF of one greedy episode")
    evaluate_.add_argument(
        "--model", default="final", help="final (model.zip), best (best_model.zip), last (newest checkpoint) or a path"
    )
    evaluate_.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="utility",
        help="utility: the learned network alone (default); collaborative: a prompted run's predictor "
        "until the switch fires, then the utility network",
    )

    plot = commands.add_parser("plot", help="plot evaluation curves, mean ± std across seeds")
    plot.set_defaults(handler=plot_command)
    plot.add_argument("paths", nargs="+", metavar="FOLDER_OR_GLOB", help="run folders, globs, or folders of runs")
    plot.add_argument("-o", "--output", default="curves.png", help="image file (default: curves.png)")
    plot.add_argument("--title", help="figure title")
    plot.add_argument("--x", choices=X_AXES, default="timesteps", help="x axis (default: timesteps)")
    plot.add_argument(
        "--group-by",
        type=_group_by_keys,
        metavar="KEYS",
        help="average the runs that share these comma-separated keys (algo, prompt, task, hyperparameter names; "
        "the task always, one panel each) and list what else differs, e.g. algo,prompt "
        "(default: algo, prompt, task and every hyperparameter but the seed)",
    )
    add_commands(commands)
    add_tune_parser(commands, _int_at_least)
    return parser


def main(argv: list[str] | None = None) -> int:
    """
    Run one ``marl`` command.

    :param argv: The arguments (``sys.argv[1:]`` when omitted).
    :return: The exit status (usage errors exit with 2 through ``SystemExit``, as argparse does).
    """
    args = build_parser().parse_args(argv)
    try:
        if getattr(args, "num_threads", 0) > 0:
            th.set_num_threads(args.num_threads)
        if getattr(args, "flush_denormals", False) and not th.set_flush_denormal(True):
            raise ValueError("--flush-denormals: this CPU cannot flush subnormal floats to zero")
        return args.handler(args)
    except (ValueError, TypeError, OSError) as error:
        print(f"marl: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 1


# ---- commands --------------------------------------------------------------------------------------------


def train_command(args: argparse.Namespace) -> int:
    """
    ``marl train``: a new run, or ``--resume`` of an interrupted one.

    :param args: The parsed ``marl train`` arguments.
    :return: The exit status.
    """
    if args.resume is not None:
        given = [f"--{name.replace('_', '-')}" for name in RUN_FLAGS if getattr(args, name) is not None]
        if given:
            raise ValueError(f"--resume takes the run's settings from its {CONFIG_FILE}; drop {', '.join(given)}")
        return resume_run(Path(args.resume), device=args.device, verbose=args.verbose, progress=args.progress)
    if args.algo is None or args.env is None:
        raise ValueError("marl train needs --algo and --env (or --resume FOLDER)")
    if args.run_folder is not None and args.log_folder is not None:
        raise ValueError("--run-folder names the run's folder itself; drop -f")
    settings = {name: getattr(args, name) for name in SETTING_FLAGS}
    config = resolve_run_config(args.algo, args.env, params=parse_params(args.params or []), **settings)
    log_folder = args.log_folder or DEFAULT_LOG_FOLDER
    return start_run(config, log_folder, run_folder=args.run_folder, verbose=args.verbose, progress=args.progress)


def eval_command(args: argparse.Namespace) -> int:
    """
    ``marl eval``: mean ± std return of the greedy policy (the utility network unless ``--controller
    collaborative``), and optionally a GIF of the utility policy.

    :param args: The parsed ``marl eval`` arguments.
    :return: The exit status.
    """
    check_eval_form(args.folder, args.policy, args.env, args.render)
    if args.policy is not None:
        print(evaluate_reference(args.policy, args.env, args.episodes, args.seed))
        return 0
    folder = Path(args.folder)
    config = read_run_config(folder)
    path = model_path(folder, args.model)
    model = load_model(path, config, args.device or config.device)
    seed = args.seed if args.seed is not None else config.seed + EVAL_SEED_OFFSET
    returns, lengths = evaluate_run(model, config, args.episodes, seed, controller=args.controller)
    print(
        f"{config.label} on {config.env}, {path} ({model.num_timesteps} steps), {args.controller} controller: "
        f"return {returns.mean():.2f} ± {returns.std():.2f} over {len(returns)} episodes (length {lengths.mean():.1f})"
    )
    if args.render is not None:
        frames = record_run_episode(model, config, seed)
        Path(args.render).parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(args.render, np.stack(frames), duration=GIF_FRAME_MS, loop=0)
        print(f"wrote {args.render} ({len(frames)} frames)")
    return 0


def plot_command(args: argparse.Namespace) -> int:
    """
    ``marl plot``: learning curves of run folders, grouped as :func:`marl.plotting.group_runs` says (by
    algorithm, prompt mode, task and every hyperparameter but the seed, or by ``--group-by``), with what differs
    within a group and which runs were cut to the steps all runs of their group have.

    :param args: The parsed ``marl plot`` arguments.
    :return: The exit status.
    """
    curves = [load_run_curve(folder, args.x) for folder in expand_run_paths(args.paths)]
    groups = group_curves(curves, args.group_by)
    plot_learning_curves(groups, args.output, title=args.title, x_axis=args.x)
    for group in groups:
        print(group.summary(args.x))
        for line in group.notes(args.x):
            print(f"  {line}")
    if args.group_by is None:
        for note in split_notes(groups):
            print(note)
    print(f"wrote {args.output}")
    return 0
