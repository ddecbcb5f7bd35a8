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
import glob
import inspect
import secrets
import sys
import time
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path
from typing import Any, NoReturn

import imageio.v3 as iio
import numpy as np
import torch as th
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from marl.algorithms import DEFAULT_ENV_BACKEND, ENV_BACKENDS, IQL, QMIX, VDN, MultiAgentAlgorithm
from marl.callbacks import CONTROLLERS, EVAL_SEED_OFFSET, MultiAgentEvalCallback, evaluate
from marl.plotting import X_AXES, GroupCurve, group_curves, load_run_curve, plot_learning_curves
from marl.run_folder import (
    BEST_MODEL_FILE,
    CONFIG_FILE,
    FINAL_MODEL_FILE,
    PROMPT_NONE,
    EpisodeCountCallback,
    RunCheckpointCallback,
    RunConfig,
    checkpoint_paths,
    configure_run_logger,
    create_run_folder,
    latest_checkpoint,
    model_checkpoints,
    prune_replay_buffers,
    read_evaluations,
    read_run_config,
    restore_callback_state,
    truncate_progress,
    write_run_config,
)
from marl.single_agent import (
    SINGLE_AGENT_ALGOS,
    check_single_agent_env,
    evaluate_single_agent,
    load_single_agent_model,
    make_single_agent_model,
    record_single_agent_episode,
    single_agent_class,
    single_agent_eval_callback,
    single_agent_keywords,
    split_env_settings,
)
from marl.tuning.cli import add_tune_parser
from marl.zoo_config import ZOO_CONFIG_DIR, keyword_stand_in, read_yaml, resolve_hyperparameters
from sb3_ctx.envs import make_task, parse_task_id
from sb3_ctx.prompting.config import PROMPT_MODES, PromptConfig

ALGOS: dict[str, type[MultiAgentAlgorithm]] = {"qmix": QMIX, "iql": IQL, "vdn": VDN}
PROMPTS: tuple[str, ...] = (PROMPT_NONE, *PROMPT_MODES)
#: ``--params`` spellings accepted for a constructor argument.
PARAM_ALIASES = {"lr": "learning_rate"}
#: Constructor arguments that flags set, so neither a zoo config nor ``--params`` may.
FLAG_OWNED = {"seed": "--seed", "prompt": "--prompt", "device": "--device", "verbose": "--verbose"}
FLAG_OWNED["tensorboard_log"] = "-f (TensorBoard events go to the run folder)"
DEFAULT_LOG_FOLDER = "logs"
DEFAULT_EVAL_FREQ = 5000
DEFAULT_EVAL_EPISODES = 20
DEFAULT_SAVE_FREQ = 10_000
DEFAULT_DEVICE = "cpu"
# Measured on a shared 2-core machine: 273 env steps/s on one thread, 18 on two (spin-waiting threads).
DEFAULT_NUM_THREADS = 1
GIF_FRAME_MS = 100
#: ``marl train`` flags that define a run, which ``--resume`` takes from the run's config.yml instead.
RUN_FLAGS: tuple[str, ...] = ("algo", "env", "prompt", "seed", "n_timesteps", "log_folder", "conf", "params")
RUN_FLAGS += ("eval_freq", "eval_episodes", "save_freq", "n_envs")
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
INTERRUPTED = 130  # 128 + SIGINT, the shell's convention
#: What ``marl train`` trains: a multi-agent learner or a single-agent one of ``sb3_ctx``.
Model = MultiAgentAlgorithm | BaseAlgorithm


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
        help='flush subnormal floats to zero on the CPU (torch.set_flush_denormal; README "Performance")',
    )

    train = commands.add_parser("train", parents=[runtime], help="train a model into a new run folder")
    train.set_defaults(handler=train_command)
    train.add_argument("--algo", choices=[*ALGOS, *SINGLE_AGENT_ALGOS], help="algorithm")
    train.add_argument("--env", help="task id, e.g. spread-3, tag-3, reference-2 (drqn: spread-1, tag-1)")
    train.add_argument("--prompt", choices=PROMPTS, help=f"contextual prompting mode (default: {PROMPT_NONE})")
    train.add_argument("--seed", type=_int_at_least(0), help="seed (default: random, recorded in config.yml)")
    train.add_argument("-n", "--n-timesteps", type=_int_at_least(1), help="env steps (default: the zoo config's)")
    train.add_argument("-f", "--log-folder", help=f"root of the run folders (default: {DEFAULT_LOG_FOLDER})")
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

    evaluate_ = commands.add_parser("eval", parents=[runtime], help="evaluate a run's greedy policy")
    evaluate_.set_defaults(handler=eval_command)
    evaluate_.add_argument("folder", help="run folder")
    evaluate_.add_argument("--episodes", type=_int_at_least(1), default=100, help="episodes (default: 100)")
    evaluate_.add_argument(
        "--seed", type=_int_at_least(0), help=f"seed of the eval envs (default: the run's seed + {EVAL_SEED_OFFSET})"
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
    from marl.bench.cli import add_commands  # here, not on top: marl.bench imports this module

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


# ---- train -----------------------------------------------------------------------------------------------


def default_conf_path(algo: str) -> Path:
    """
    The zoo config of an algorithm: ``zoo_configs/<algo>.yml`` as shipped with the package.

    :param algo: Algorithm name.
    :return: The file.
    """
    path = ZOO_CONFIG_DIR / f"{algo}.yml"
    if not path.is_file():
        raise FileNotFoundError(f"no zoo config for {algo}: looked for {path}; pass --conf")
    return path


def parse_param_value(text: str) -> Any:
    """
    Read a ``--params`` value as a YAML scalar (or flow collection).

    :param text: e.g. ``"0.001"``, ``"true"``, ``"null"``, ``"[1, 2]"``.
    :return: The value; ``1e-3``-style numbers (strings for YAML 1.1) become floats, ``None`` becomes None.
    """
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"--params: cannot read the value {text!r}: {error}") from error
    if isinstance(value, str):
        if value == "None":
            return None
        try:
            return float(value)
        except ValueError:
            return value
    return value


def parse_params(items: list[str]) -> dict[str, Any]:
    """
    Turn ``--params`` items into overrides for :func:`resolve_hyperparameters`.

    :param items: ``key:value`` strings; ``lr`` stands for ``learning_rate``, ``prompt_config.<field>``
        sets one field of the prompt config.
    :return: The overrides, with ``prompt_config`` as a mapping (see :func:`nest_params`).
    """
    params: dict[str, Any] = {}
    for item in items:
        key, separator, text = item.partition(":")
        if not separator or not key:
            raise ValueError(f"--params takes key:value pairs, got {item!r}")
        params[key] = parse_param_value(text)
    return nest_params(params)


def nest_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    :param params: ``--params`` keys to values, e.g. ``{"prompt_config.sample_width": 10, "lr": 0.001}``.
    :return: Zoo-entry overrides, e.g. ``{"prompt_config": {"sample_width": 10}, "learning_rate": 0.001}``.
    :raises ValueError: A dotted key other than ``prompt_config.<field>``, or a field of a ``prompt_config`` set
        to a value that is not a mapping.
    """
    overrides: dict[str, Any] = {}
    for key, value in params.items():
        key = PARAM_ALIASES.get(key, key)
        head, dot, field = key.partition(".")
        if not dot:
            overrides[key] = value
            continue
        if head != "prompt_config" or not field or "." in field:
            raise ValueError(f"--params: only prompt_config.<field> keys may be dotted, got {key!r}")
        section = overrides.setdefault("prompt_config", {})
        if not isinstance(section, dict):
            raise ValueError(f"--params: prompt_config is {section!r}, so {key!r} cannot set a field of it")
        section[field] = value
    return overrides


def constructor_keywords(algorithm: type[MultiAgentAlgorithm]) -> Callable[..., None]:
    """
    A stand-in whose signature lists every keyword argument of the algorithm's constructor, for
    :func:`resolve_hyperparameters`: ``QMIX`` takes the base class's arguments through ``**kwargs``,
    which ``inspect.signature`` alone cannot see.

    :param algorithm: The class.
    :return: A callable with that signature.
    """
    names = []
    for klass in reversed(algorithm.__mro__):
        init = vars(klass).get("__init__")
        if klass is object or init is None:
            continue
        for parameter in list(inspect.signature(init).parameters.values())[1:]:
            if parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY):
                names.append(parameter.name)
    return keyword_stand_in(names)


def run_hyperparameters(
    algo: str, env: str, prompt: str, conf: Path, params: dict[str, Any]
) -> tuple[dict[str, Any], int | None]:
    """
    The constructor arguments of one run: the zoo config's entry for ``env`` with ``--params`` on top.

    Plain and prompted runs share every argument; a prompted run also gets the full ``prompt_config`` (so its
    ``config.yml`` records every prompting setting), a plain one none.

    :param algo: A ``--algo`` choice.
    :param env: Task id (or, for the single-agent learners, gymnasium id); an unknown one names the valid ones.
    :param prompt: ``"none"``, ``"tree"`` or ``"pool"``.
    :param conf: The zoo config file.
    :param params: Overrides from :func:`parse_params`.
    :return: The arguments and the entry's ``n_timesteps`` (``None`` if it has none).
    """
    if algo in SINGLE_AGENT_ALGOS:
        check_single_agent_env(algo, env)
        algorithm: Callable[..., Any] = single_agent_keywords(algo)
    else:
        parse_task_id(env)
        algorithm = constructor_keywords(ALGOS[algo])
    hyperparameters, n_timesteps = resolve_hyperparameters(read_yaml(conf), env, algorithm, params, source=str(conf))
    owned = sorted(set(hyperparameters) & set(FLAG_OWNED))
    if owned:
        raise ValueError(f"{owned} must be set by {', '.join(FLAG_OWNED[k] for k in owned)}, not in {conf} or --params")
    if algo in SINGLE_AGENT_ALGOS:
        split_env_settings(env, hyperparameters)  # validate now, before the run folder is made
    else:
        # Every multi-agent run records its backend, so that a config.yml without one is an older run's (mpe2).
        backend = hyperparameters.setdefault("env_backend", DEFAULT_ENV_BACKEND)
        if not isinstance(backend, str) or backend not in ENV_BACKENDS:
            raise ValueError(
                f"env_backend must be one of {list(ENV_BACKENDS)}, got {backend!r} (from {conf} or --params)"
            )
    prompt_config = hyperparameters.pop("prompt_config", None)
    if prompt != PROMPT_NONE:
        hyperparameters["prompt_config"] = PromptConfig.from_dict(prompt_config).to_dict()
    return hyperparameters, n_timesteps


def resolve_run_config(args: argparse.Namespace) -> RunConfig:
    """
    The run's settings from the flags and the zoo config, validated (but no model built yet).

    :param args: ``marl train`` arguments.
    :return: The config that ``config.yml`` will hold.
    """
    if args.algo is None or args.env is None:
        raise ValueError("marl train needs --algo and --env (or --resume FOLDER)")
    conf = Path(args.conf) if args.conf is not None else default_conf_path(args.algo)
    # The shipped config is recorded by its place in the package, so config.yml names no path of this machine.
    conf_name = args.conf if args.conf is not None else conf.relative_to(ZOO_CONFIG_DIR.parent.parent).as_posix()
    params = parse_params(args.params or [])
    prompt = args.prompt or PROMPT_NONE
    hyperparameters, n_timesteps = run_hyperparameters(args.algo, args.env, prompt, conf, params)
    if args.n_envs is not None:
        hyperparameters["n_envs"] = args.n_envs
    n_timesteps = args.n_timesteps if args.n_timesteps is not None else n_timesteps
    if n_timesteps is None or n_timesteps < 1:
        raise ValueError(f"{conf} gives no n_timesteps >= 1 for {args.env}; pass -n")
    return RunConfig(
        algo=args.algo,
        env=args.env,
        prompt=prompt,
        seed=args.seed if args.seed is not None else secrets.randbelow(2**31),
        n_timesteps=n_timesteps,
        eval_freq=DEFAULT_EVAL_FREQ if args.eval_freq is None else args.eval_freq,
        eval_episodes=DEFAULT_EVAL_EPISODES if args.eval_episodes is None else args.eval_episodes,
        save_freq=DEFAULT_SAVE_FREQ if args.save_freq is None else args.save_freq,
        device=args.device or DEFAULT_DEVICE,
        hyperparameters=hyperparameters,
        conf=conf_name,
        params=params,
    )


def make_model(config: RunConfig) -> Model:
    """
    Build the model a run config describes (its constructor validates the hyperparameters).

    :param config: The run's settings.
    :return: A new, untrained model.
    """
    if config.algo in SINGLE_AGENT_ALGOS:
        return make_single_agent_model(config)
    prompt = None if config.prompt == PROMPT_NONE else config.prompt
    return ALGOS[config.algo](
        config.env, seed=config.seed, prompt=prompt, device=config.device, **config.hyperparameters
    )


def train_command(args: argparse.Namespace) -> int:
    """
    ``marl train``: a new run, or ``--resume`` of an interrupted one.

    :param args: The parsed ``marl train`` arguments.
    :return: The exit status.
    """
    if args.resume is not None:
        return resume_run(args)
    config = resolve_run_config(args)
    model = make_model(config)
    folder = create_run_folder(args.log_folder or DEFAULT_LOG_FOLDER, config.algo, config.prompt, config.env)
    write_run_config(folder, config)
    if args.verbose >= 1:
        print(f"marl: training {config.label} on {config.env} for {config.n_timesteps} steps into {folder}")
    return run_training(model, config, folder, args, resume=False)


def resume_run(args: argparse.Namespace) -> int:
    """
    Continue the run in ``args.resume`` from its newest checkpoint until its ``n_timesteps``; ``progress.csv``
    and ``evaluations.npz`` lose what was logged after that checkpoint (it is replayed) and are then continued.

    A checkpoint with a training state (see :class:`~marl.run_folder.RunCheckpointCallback`) resumes exactly:
    the evaluations and the final model are those of the uninterrupted run (on the device it was trained on).
    One without (written before exact resume) resumes approximately, as it always did: the model and replay
    buffer, with the training envs re-seeded from ``seed + num_timesteps``.

    :param args: The parsed ``marl train --resume FOLDER`` arguments.
    :return: The exit status.
    """
    given = [f"--{name.replace('_', '-')}" for name in RUN_FLAGS if getattr(args, name) is not None]
    if given:
        raise ValueError(f"--resume takes the run's settings from its {CONFIG_FILE}; drop {', '.join(given)}")
    folder = Path(args.resume)
    config = read_run_config(folder)
    if (folder / FINAL_MODEL_FILE).is_file():
        print(f"marl: {folder} is complete ({FINAL_MODEL_FILE} is there); nothing to resume")
        return 0
    checkpoint = latest_checkpoint(folder)
    if checkpoint is None:
        raise FileNotFoundError(f"{folder} has no checkpoint with a replay buffer to resume from (see --save-freq)")
    model: Model
    training_state: dict[str, Any] | None = None
    if checkpoint.training_state is not None:
        if args.device is not None and args.device != config.device:
            raise ValueError(
                f"--device {args.device}: an exact resume continues on the run's device ({config.device}); drop "
                "--device, or delete the training state in checkpoints/ to resume approximately on another device"
            )
        single_agent = config.algo in SINGLE_AGENT_ALGOS
        model_class = single_agent_class(config.algo, config.prompt) if single_agent else ALGOS[config.algo]
        model, training_state = model_class.load_training_state(checkpoint.training_state, checkpoint.replay_buffer)
    else:
        print(
            f"marl: {checkpoint.model} has no training state (a checkpoint written before exact resume, or on a "
            "second Ctrl-C): resuming approximately, from the model and replay buffer with re-seeded envs",
            file=sys.stderr,
        )
        model = load_model(checkpoint.model, config, args.device or config.device, train=True)
        model.load_replay_buffer(checkpoint.replay_buffer)
    # What was logged after the checkpoint is replayed now, so it goes.
    truncate_progress(folder, model.num_timesteps)
    evaluations = read_evaluations(folder)
    if evaluations is not None:
        evaluations.up_to(model.num_timesteps).save(folder)
    if args.verbose >= 1:
        exactly = "" if training_state is not None else " (approximately)"
        print(f"marl: resuming {folder} at step {model.num_timesteps} of {config.n_timesteps}{exactly}")
    return run_training(model, config, folder, args, resume=True, training_state=training_state)


def load_model(path: Path, config: RunConfig, device: str, train: bool = False) -> Model:
    """
    :param path: A model zip of the run.
    :param config: The run's settings.
    :param device: Torch device.
    :param train: Ready to continue training (a single-agent model gets its training env).
    :return: The loaded model.
    """
    if config.algo in SINGLE_AGENT_ALGOS:
        return load_single_agent_model(path, config, device, train=train)
    return ALGOS[config.algo].load(path, device=device)


def _calls(env_steps: int, n_envs: int) -> int:
    """Env steps to callback calls (each call is ``n_envs`` steps), at least one."""
    return max(env_steps // n_envs, 1)


def run_training(
    model: Model,
    config: RunConfig,
    folder: Path,
    args: argparse.Namespace,
    resume: bool,
    training_state: dict[str, Any] | None = None,
) -> int:
    """
    Train ``model`` up to ``config.n_timesteps`` with the run's logger, checkpoints and evaluations.

    On Ctrl-C a resume point is saved at the next loop boundary so that ``--resume`` continues from there exactly
    (without checkpoints, or on a second Ctrl-C, the model and buffer are saved at once, for an approximate one).

    :param model: A new model, or one loaded from a checkpoint with its replay buffer.
    :param config: The run's settings.
    :param folder: The run folder.
    :param args: The ``marl train`` arguments (``verbose``, ``progress``).
    :param resume: Whether ``model`` continues the run (its counters, progress.csv and evaluations go on).
    :param training_state: What ``load_training_state`` returned with ``model`` (an exact resume), else ``None``.
    :return: The exit status (130 when interrupted).
    """
    model.set_logger(configure_run_logger(folder, stdout=args.verbose >= 2, append=resume))
    # The learner installs the prompting lifecycle (MCT2Callback) itself.
    callbacks: list[BaseCallback] = [EpisodeCountCallback()]
    calls_done = model.num_timesteps // model.n_envs
    checkpoints: RunCheckpointCallback | None = None
    if config.save_freq > 0:
        resumed_rng = None if training_state is None else training_state["rng"]
        save_freq = _calls(config.save_freq, model.n_envs)
        checkpoints = RunCheckpointCallback(folder, save_freq, verbose=args.verbose, resumed_rng=resumed_rng)
        callbacks.append(checkpoints)
    evaluation = make_eval_callback(config, model, folder, verbose=min(args.verbose, 1))
    if evaluation is not None:
        evaluation_state = None if training_state is None else training_state.get("callbacks", {}).get("evaluation")
        if evaluation_state is not None:
            restore_callback_state(evaluation, evaluation_state)
        else:
            _restore_evaluations(evaluation, folder)
        if checkpoints is not None:
            checkpoints.track("evaluation", evaluation)
        callbacks.append(evaluation)
    for callback in callbacks:
        # A resumed run keeps counting calls where it stopped, so evaluations and checkpoints stay on its grid.
        callback.n_calls = calls_done
    start_steps, start_time = model.num_timesteps, time.perf_counter()
    try:
        with nullcontext() if checkpoints is None else checkpoints.deferring_interrupts():
            model.learn(
                config.n_timesteps - model.num_timesteps,
                callback=callbacks,
                reset_num_timesteps=not resume,
                progress_bar=args.progress,
            )
    except KeyboardInterrupt:
        model_path, buffer_path = checkpoint_paths(folder, model.num_timesteps)
        if checkpoints is None or checkpoints.interrupted_at is None:
            model.save(model_path)
            model.save_replay_buffer(buffer_path)
            prune_replay_buffers(folder, keep=model.num_timesteps)
        resumable = latest_checkpoint(folder)  # older than this step where the disk had no room (a warning said so)
        advice = (
            "no resume point to continue from"
            if resumable is None
            else f"continue from step {resumable.timesteps} with: marl train --resume {folder}"
        )
        print(f"marl: interrupted at step {model.num_timesteps}; saved {model_path}; {advice}", file=sys.stderr)
        return INTERRUPTED
    finally:
        model.logger.close()
    model.save(folder / FINAL_MODEL_FILE)
    elapsed = time.perf_counter() - start_time
    summary = (
        f"marl: {config.label} on {config.env} (seed {config.seed}): {model.num_timesteps} steps, "
        f"{(model.num_timesteps - start_steps) / max(elapsed, 1e-9):.0f} steps/s"
    )
    if evaluation is not None and len(evaluation.evaluations_results) > 0:
        last = np.asarray(evaluation.evaluations_results[-1])
        summary += f"; last eval {last.mean():.2f} ± {last.std():.2f}, best {evaluation.best_mean_reward:.2f}"
    print(f"{summary}; saved {folder / FINAL_MODEL_FILE}")
    return 0


def make_eval_callback(
    config: RunConfig,
    model: Model,
    folder: Path,
    verbose: int,
    callback_after_eval: BaseCallback | None = None,
    save_best: bool = True,
) -> MultiAgentEvalCallback | EvalCallback | None:
    """
    The run's periodic greedy evaluation (every ``config.eval_freq`` env steps), writing ``evaluations.npz``.

    :param config: The run's settings.
    :param model: The model (its ``n_envs`` turns env steps into callback calls).
    :param folder: The run folder.
    :param verbose: 1 prints every evaluation.
    :param callback_after_eval: Run after every evaluation (it may stop training).
    :param save_best: Also keep the best model as ``best_model.zip``.
    :return: The callback, or ``None`` when the run does not evaluate.
    """
    if config.eval_freq == 0:
        return None
    eval_freq = _calls(config.eval_freq, model.n_envs)
    if config.algo in SINGLE_AGENT_ALGOS:
        return single_agent_eval_callback(config, folder, verbose, eval_freq, callback_after_eval, save_best)
    return MultiAgentEvalCallback(
        n_eval_episodes=config.eval_episodes,
        eval_freq=eval_freq,
        log_path=str(folder),
        best_model_save_path=str(folder) if save_best else None,
        callback_after_eval=callback_after_eval,
        verbose=verbose,
    )


def _restore_evaluations(evaluation: MultiAgentEvalCallback | EvalCallback, folder: Path) -> None:
    """Load a resumed run's ``evaluations.npz`` into the callback, which rewrites the whole file each time."""
    evaluations = read_evaluations(folder)
    if evaluations is None or len(evaluations.timesteps) == 0:
        return
    evaluation.evaluations_timesteps = evaluations.timesteps.tolist()
    evaluation.evaluations_results = evaluations.results.tolist()
    evaluation.evaluations_length = evaluations.ep_lengths.tolist()
    evaluation.best_mean_reward = float(evaluations.results.mean(axis=1).max())


# ---- eval ------------------------------------------------------------------------------------------------


def model_path(folder: Path, choice: str) -> Path:
    """
    The model file ``--model`` names.

    :param folder: The run folder.
    :param choice: ``final``, ``best``, ``last`` or a path.
    :return: An existing file.
    """
    if choice == "final":
        path = folder / FINAL_MODEL_FILE
        hint = "the run has not finished; use --model best, --model last or a checkpoint path"
    elif choice == "best":
        path, hint = folder / BEST_MODEL_FILE, "the run has not evaluated yet; use --model final or last"
    elif choice == "last":
        checkpoints = model_checkpoints(folder)
        if not checkpoints:
            raise FileNotFoundError(f"{folder} has no checkpoints; use --model final or best")
        return checkpoints[-1][1]
    else:
        path, hint = Path(choice), "--model takes final, best, last or the path of a model zip"
    if not path.is_file():
        raise FileNotFoundError(f"no model at {path}: {hint}")
    return path


def record_episode(model: MultiAgentAlgorithm, task_id: str, seed: int | None) -> list[np.ndarray]:
    """
    Play one greedy episode and keep the env's RGB frames, on an mpe2 env whatever the model's ``env_backend``
    (the vector backend does not render; both play the same episodes).

    :param model: The model; it acts decentralised through :meth:`~MultiAgentAlgorithm.predict`.
    :param task_id: The task.
    :param seed: Seed of the episode.
    :return: ``episode length + 1`` frames, uint8 ``[H, W, 3]``.
    """
    env = make_task(task_id, render_mode="rgb_array")
    try:
        obs, _, _ = env.reset(seed=seed)
        frames = [env.render()]
        state, done = None, False
        while not done:
            actions, state = model.predict(obs, state=state, deterministic=True)
            obs, _, _, terminated, truncated, _ = env.step(actions)
            frames.append(env.render())
            done = terminated or truncated
    finally:
        env.close()
    return frames


def eval_command(args: argparse.Namespace) -> int:
    """
    ``marl eval``: mean ± std return of the greedy policy (the utility network unless ``--controller
    collaborative``), and optionally a GIF of the utility policy.

    :param args: The parsed ``marl eval`` arguments.
    :return: The exit status.
    """
    if args.render is not None and Path(args.render).suffix.lower() != ".gif":
        raise ValueError(f"--render writes a GIF; give a file name ending in .gif, got {args.render!r}")
    folder = Path(args.folder)
    config = read_run_config(folder)
    path = model_path(folder, args.model)
    model = load_model(path, config, args.device or config.device)
    seed = args.seed if args.seed is not None else config.seed + EVAL_SEED_OFFSET
    single_agent = config.algo in SINGLE_AGENT_ALGOS
    if single_agent and args.controller != "utility":
        raise ValueError(f"--controller {args.controller} is for the multi-agent algorithms, not {config.algo}")
    if single_agent:
        returns, lengths = evaluate_single_agent(model, config.env, args.episodes, seed)
    else:
        returns, lengths = evaluate(model, n_episodes=args.episodes, seed=seed, controller=args.controller)
    print(
        f"{config.label} on {config.env}, {path} ({model.num_timesteps} steps), {args.controller} controller: "
        f"return {returns.mean():.2f} ± "
        f"{returns.std():.2f} over {len(returns)} episodes (length {lengths.mean():.1f})"
    )
    if args.render is not None:
        record = record_single_agent_episode if single_agent else record_episode
        frames = record(model, config.env, seed)
        Path(args.render).parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(args.render, np.stack(frames), duration=GIF_FRAME_MS, loop=0)
        print(f"wrote {args.render} ({len(frames)} frames)")
    return 0


# ---- plot ------------------------------------------------------------------------------------------------


def expand_run_paths(paths: list[str]) -> list[Path]:
    """
    Run folders from the command line: folders, globs (expanded here when the shell did not), and folders
    of runs (every run folder below them).

    :param paths: The arguments.
    :return: Run folders, without duplicates, in the order given.
    """
    folders: list[Path] = []
    for text in paths:
        matches = sorted(glob.glob(text)) if any(c in text for c in "*?[") else [text]
        if not matches or not Path(matches[0]).exists():
            raise FileNotFoundError(f"no run folder matches {text!r}")
        for match in map(Path, matches):
            if not match.is_dir():
                raise ValueError(f"{match} is not a run folder")
            below = [match] if (match / CONFIG_FILE).is_file() else sorted(p.parent for p in match.rglob(CONFIG_FILE))
            if not below:
                raise FileNotFoundError(f"{match} is not a run folder (no {CONFIG_FILE}) and holds none")
            folders.extend(folder for folder in below if folder not in folders)
    return folders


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
        print(
            f"{group.label} on {group.env}: {group.n_runs} run(s), {group.mean[-1]:.2f} ± {group.std[-1]:.2f} "
            f"at {group.x[-1]:.0f} {args.x}"
        )
        for line in group.notes(args.x):
            print(f"  {line}")
    if args.group_by is None:
        for note in split_notes(groups):
            print(note)
    print(f"wrote {args.output}")
    return 0


def split_notes(groups: list[GroupCurve]) -> list[str]:
    """
    :param groups: From :func:`marl.plotting.group_curves` (default grouping).
    :return: One line per algorithm and prompt mode drawn as several curves, naming what their runs differ in.
    """
    split: dict[tuple[str, str, str], list[GroupCurve]] = {}
    for group in groups:
        split.setdefault((group.env, group.algo, group.prompt), []).append(group)
    notes = []
    for (env, algo, prompt), members in split.items():
        if len(members) > 1:
            names = ", ".join(dict.fromkeys(name for group in members for name, _ in group.named))
            method = algo.upper() + ("" if prompt == PROMPT_NONE else f"+{prompt}")
            notes.append(
                f"{method} on {env}: {len(members)} curves, its runs differ in {names} "
                "(--group-by algo,prompt draws one, listing the differences)"
            )
    return notes
