"""
The experiment layer behind ``marl train``, ``marl eval``, ``marl bench`` and ``marl tune``, after
rl-baselines3-zoo's ``exp_manager``: ``--params`` parsing, a run's settings resolved from its zoo config
(:func:`resolve_run_config`), making and loading its model, training a run into its folder and resuming one.

::

    config = resolve_run_config("qmix", "spread-3", prompt="tree", seed=0, n_timesteps=20_000)
    status = start_run(config, "logs")      # logs/qmix_tree/spread-3_1/
    status = resume_run(Path("logs/qmix_tree/spread-3_1"))
"""

from __future__ import annotations

import secrets
import sys
import time
from collections.abc import Mapping, Sequence
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from marl.checkpointing import (
    RunCheckpointCallback,
    checkpoint_paths,
    latest_checkpoint,
    model_checkpoints,
    prune_replay_buffers,
    restore_callback_state,
)
from marl.registry import PROMPT_NONE, PROMPTS, EvalCallbackType, Model, algorithm_entry
from marl.run_folder import (
    BEST_MODEL_FILE,
    FINAL_MODEL_FILE,
    EpisodeCountCallback,
    RunConfig,
    configure_run_logger,
    create_run_folder,
    prepare_run_folder,
    read_evaluations,
    read_run_config,
    truncate_progress,
    write_run_config,
)
from marl.zoo_config import (
    MERGED_SECTIONS,
    conf_file,
    conf_name,
    default_conf_path,
    read_yaml,
    resolve_hyperparameters,
)
from sb3_ctx.prompting.config import PromptConfig

#: ``--params`` spellings accepted for a constructor argument.
PARAM_ALIASES = {"lr": "learning_rate"}
#: Constructor arguments that flags set, so neither a zoo config nor ``--params`` may.
FLAG_OWNED = {"seed": "--seed", "prompt": "--prompt", "device": "--device", "verbose": "--verbose"}
FLAG_OWNED["tensorboard_log"] = "-f (TensorBoard events go to the run folder)"
DEFAULT_EVAL_FREQ = 5000
DEFAULT_EVAL_EPISODES = 20
DEFAULT_SAVE_FREQ = 10_000
DEFAULT_DEVICE = "cpu"
INTERRUPTED = 130  # 128 + SIGINT, the shell's convention


# ---- settings --------------------------------------------------------------------------------------------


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


def parse_params(items: Sequence[str]) -> dict[str, Any]:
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


def nest_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """
    :param params: ``--params`` keys to values, e.g. ``{"prompt_config.sample_width": 10, "lr": 0.001}`` (an
        already nested ``prompt_config`` or ``env_kwargs`` mapping is kept).
    :return: Zoo-entry overrides, e.g. ``{"prompt_config": {"sample_width": 10}, "learning_rate": 0.001}``.
    :raises ValueError: A dotted key other than ``<section>.<field>`` for a section of :data:`MERGED_SECTIONS`
        (``prompt_config``, ``env_kwargs``), or a field of a section set to a value that is not a mapping.
    """
    overrides: dict[str, Any] = {}
    for key, value in params.items():
        key = PARAM_ALIASES.get(key, key)
        head, dot, field = key.partition(".")
        if not dot:
            overrides[key] = value
            continue
        if head not in MERGED_SECTIONS or not field or "." in field:
            sections = " or ".join(f"{name}.<field>" for name in MERGED_SECTIONS)
            raise ValueError(f"--params: only {sections} keys may be dotted, got {key!r}")
        section = overrides.setdefault(head, {})
        if not isinstance(section, dict):
            raise ValueError(f"--params: {head} is {section!r}, so {key!r} cannot set a field of it")
        section[field] = value
    return overrides


def run_hyperparameters(
    algo: str, env: str, prompt: str, conf: Path, params: Mapping[str, Any]
) -> tuple[dict[str, Any], int | None]:
    """
    The constructor arguments of one run: the zoo config's entry for ``env`` with ``--params`` on top.

    Plain and prompted runs share every argument; a prompted run also gets the full ``prompt_config`` (so its
    ``config.yml`` records every prompting setting), a plain one none.

    :param algo: A ``--algo`` choice.
    :param env: Task id (or, for the single-agent learners, gymnasium id); an unknown one names the valid ones.
    :param prompt: A ``--prompt`` choice.
    :param conf: The zoo config file.
    :param params: Overrides from :func:`parse_params`.
    :return: The arguments and the entry's ``n_timesteps`` (``None`` if it has none).
    """
    entry = algorithm_entry(algo)
    if prompt not in PROMPTS:
        raise ValueError(f"unknown prompt {prompt!r}; valid: {', '.join(PROMPTS)}")
    entry.check_env(env)
    hyperparameters, n_timesteps = resolve_hyperparameters(
        read_yaml(conf), env, entry.keywords(), dict(params), source=str(conf)
    )
    owned = sorted(set(hyperparameters) & set(FLAG_OWNED))
    if owned:
        raise ValueError(f"{owned} must be set by {', '.join(FLAG_OWNED[k] for k in owned)}, not in {conf} or --params")
    entry.check_hyperparameters(env, hyperparameters, f"{conf} or --params")
    prompt_config = hyperparameters.pop("prompt_config", None)
    if PROMPTS[prompt] is not None:
        hyperparameters["prompt_config"] = PromptConfig.from_dict(prompt_config).to_dict()
    return hyperparameters, n_timesteps


def resolve_run_config(
    algo: str,
    env: str,
    *,
    prompt: str | None = None,
    seed: int | None = None,
    n_timesteps: int | None = None,
    conf: str | None = None,
    params: Mapping[str, Any] | None = None,
    eval_freq: int | None = None,
    eval_episodes: int | None = None,
    save_freq: int | None = None,
    n_envs: int | None = None,
    device: str | None = None,
) -> RunConfig:
    """
    A run's settings from its zoo config and what the caller sets, validated (but no model built yet). Each
    ``None`` takes the default (the zoo config's ``n_timesteps``, a random seed, ...).

    :param algo: Algorithm.
    :param env: Task id.
    :param prompt: Prompt kind (default ``none``).
    :param seed: Seed (default: random, recorded).
    :param n_timesteps: Env steps of the run.
    :param conf: The zoo config, as :func:`~marl.zoo_config.conf_file` reads it (default: the shipped one).
    :param params: Overrides of the zoo config's entry, by ``--params`` key (see :func:`nest_params`).
    :param eval_freq: Env steps between evaluations, 0: never.
    :param eval_episodes: Episodes per evaluation.
    :param save_freq: Env steps between checkpoints, 0: never.
    :param n_envs: Envs played side by side (default: the zoo config's).
    :param device: Torch device.
    :return: The config that ``config.yml`` will hold; it names a shipped zoo config by its place in the
        package, never by this machine's path.
    """
    algorithm_entry(algo)  # an unknown one is named before its zoo config is looked for
    path = conf_file(conf) if conf is not None else default_conf_path(algo)
    overrides = nest_params(params or {})
    prompt = prompt or PROMPT_NONE
    hyperparameters, conf_steps = run_hyperparameters(algo, env, prompt, path, overrides)
    if n_envs is not None:
        hyperparameters["n_envs"] = n_envs
    n_timesteps = n_timesteps if n_timesteps is not None else conf_steps
    if n_timesteps is None or n_timesteps < 1:
        raise ValueError(f"{path} gives no n_timesteps >= 1 for {env}; pass -n")
    return RunConfig(
        algo=algo,
        env=env,
        prompt=prompt,
        seed=seed if seed is not None else secrets.randbelow(2**31),
        n_timesteps=n_timesteps,
        eval_freq=DEFAULT_EVAL_FREQ if eval_freq is None else eval_freq,
        eval_episodes=DEFAULT_EVAL_EPISODES if eval_episodes is None else eval_episodes,
        save_freq=DEFAULT_SAVE_FREQ if save_freq is None else save_freq,
        device=device or DEFAULT_DEVICE,
        hyperparameters=hyperparameters,
        conf=conf_name(path, conf),
        params=overrides,
    )


# ---- models ----------------------------------------------------------------------------------------------


def make_model(config: RunConfig) -> Model:
    """
    Build the model a run config describes (its constructor validates the hyperparameters).

    :param config: The run's settings.
    :return: A new, untrained model.
    """
    return algorithm_entry(config.algo).make(config)


def load_model(path: Path, config: RunConfig, device: str, train: bool = False) -> Model:
    """
    :param path: A model zip of the run.
    :param config: The run's settings.
    :param device: Torch device.
    :param train: Ready to continue training (a single-agent model gets its training env).
    :return: The loaded model.
    """
    return algorithm_entry(config.algo).load(path, config, device, train=train)


def model_path(folder: Path, choice: str) -> Path:
    """
    The model file of a run that ``marl eval --model`` names.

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


# ---- training --------------------------------------------------------------------------------------------


def _calls(env_steps: int, n_envs: int) -> int:
    """Env steps to callback calls (each call is ``n_envs`` steps), at least one."""
    return max(env_steps // n_envs, 1)


def make_eval_callback(
    config: RunConfig,
    model: Model,
    folder: Path,
    verbose: int,
    callback_after_eval: BaseCallback | None = None,
    save_best: bool = True,
) -> EvalCallbackType | None:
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
    return algorithm_entry(config.algo).eval_callback(
        config, folder, eval_freq, verbose, callback_after_eval, save_best
    )


class PromptedRatioPrinter(BaseCallback):
    """
    Run after each evaluation of a prompted run: prints the share of training steps the predictor drove
    (``prompt/ratio`` of the last 100 training episodes), so that the screen shows whether prompting acts.
    """

    def _on_step(self) -> bool:
        prompting = self.model.prompt_callback  # type: ignore[attr-defined]
        ratio = None if prompting is None else prompting.prompted_ratio
        shown = "no training episode yet" if ratio is None else f"{ratio:.1%} of training steps"
        print(f"Prompted steps: {shown} (the last 100 training episodes)")
        return True


def _restore_evaluations(evaluation: EvalCallbackType, folder: Path) -> None:
    """Load a resumed run's ``evaluations.npz`` into the callback, which rewrites the whole file each time."""
    evaluations = read_evaluations(folder)
    if evaluations is None or len(evaluations.timesteps) == 0:
        return
    evaluation.evaluations_timesteps = evaluations.timesteps.tolist()
    evaluation.evaluations_results = evaluations.results.tolist()
    evaluation.evaluations_length = evaluations.ep_lengths.tolist()
    evaluation.best_mean_reward = float(evaluations.results.mean(axis=1).max())
    if evaluations.win_rates is not None and hasattr(evaluation, "evaluations_win_rates"):
        evaluation.evaluations_win_rates = evaluations.win_rates.tolist()


def start_run(
    config: RunConfig,
    log_folder: str | Path,
    *,
    run_folder: str | Path | None = None,
    model: Model | None = None,
    verbose: int = 1,
    progress: bool = False,
) -> int:
    """
    Train a new run: make its folder (``<log_folder>/<algo>[_<prompt>]/<env>_<k>``, or ``run_folder`` itself),
    write its ``config.yml`` and train it.

    :param config: The run's settings (from :func:`resolve_run_config`).
    :param log_folder: The root of the run folders.
    :param run_folder: Train into exactly this folder instead (created if absent; it may hold no run yet).
    :param model: The model to train, if the caller prepared one (default: :func:`make_model`).
    :param verbose: As :func:`run_training`.
    :param progress: Show a progress bar.
    :return: The exit status (130 when interrupted).
    """
    model = make_model(config) if model is None else model
    if run_folder is not None:
        folder = prepare_run_folder(run_folder)
    else:
        folder = create_run_folder(log_folder, config.algo, config.prompt, config.env)
    write_run_config(folder, config)
    if verbose >= 1:
        print(f"marl: training {config.label} on {config.env} for {config.n_timesteps} steps into {folder}")
    return run_training(model, config, folder, verbose=verbose, progress=progress)


def resume_run(folder: Path, *, device: str | None = None, verbose: int = 1, progress: bool = False) -> int:
    """
    Continue the run in ``folder`` from its newest checkpoint until its ``n_timesteps``; ``progress.csv``
    and ``evaluations.npz`` lose what was logged after that checkpoint (it is replayed) and are then continued.

    A checkpoint with a training state (see :class:`~marl.checkpointing.RunCheckpointCallback`) resumes exactly:
    the evaluations and the final model are those of the uninterrupted run (on the device it was trained on).
    One without (written before exact resume) resumes approximately, as it always did: the model and replay
    buffer, with the training envs re-seeded from ``seed + num_timesteps``.

    :param folder: The run folder.
    :param device: Torch device of an approximate resume (default: the run's).
    :param verbose: As :func:`run_training`.
    :param progress: Show a progress bar.
    :return: The exit status.
    """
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
        if device is not None and device != config.device:
            raise ValueError(
                f"--device {device}: an exact resume continues on the run's device ({config.device}); drop "
                "--device, or delete the training state in checkpoints/ to resume approximately on another device"
            )
        entry = algorithm_entry(config.algo)
        model, training_state = entry.load_training_state(config, checkpoint.training_state, checkpoint.replay_buffer)
    else:
        print(
            f"marl: {checkpoint.model} has no training state (a checkpoint written before exact resume, or on a "
            "second Ctrl-C): resuming approximately, from the model and replay buffer with re-seeded envs",
            file=sys.stderr,
        )
        model = load_model(checkpoint.model, config, device or config.device, train=True)
        model.load_replay_buffer(checkpoint.replay_buffer)
    # What was logged after the checkpoint is replayed now, so it goes.
    truncate_progress(folder, model.num_timesteps)
    evaluations = read_evaluations(folder)
    if evaluations is not None:
        evaluations.up_to(model.num_timesteps).save(folder)
    if verbose >= 1:
        exactly = "" if training_state is not None else " (approximately)"
        print(f"marl: resuming {folder} at step {model.num_timesteps} of {config.n_timesteps}{exactly}")
    return run_training(
        model, config, folder, verbose=verbose, progress=progress, resume=True, training_state=training_state
    )


def run_training(
    model: Model,
    config: RunConfig,
    folder: Path,
    *,
    verbose: int = 1,
    progress: bool = False,
    resume: bool = False,
    training_state: dict[str, Any] | None = None,
) -> int:
    """
    Train ``model`` up to ``config.n_timesteps`` with the run's logger, checkpoints and evaluations.

    On Ctrl-C a resume point is saved at the next loop boundary so that ``--resume`` continues from there exactly
    (without checkpoints, or on a second Ctrl-C, the model and buffer are saved at once, for an approximate one).

    :param model: A new model, or one loaded from a checkpoint with its replay buffer.
    :param config: The run's settings.
    :param folder: The run folder.
    :param verbose: 0: the summary only, 1: every evaluation, 2: the logger's tables too.
    :param progress: Show a progress bar.
    :param resume: Whether ``model`` continues the run (its counters, progress.csv and evaluations go on).
    :param training_state: What ``load_training_state`` returned with ``model`` (an exact resume), else ``None``.
    :return: The exit status (130 when interrupted).
    """
    model.set_logger(configure_run_logger(folder, stdout=verbose >= 2, append=resume))
    # The learner installs the prompting lifecycle (MCT2Callback) itself.
    callbacks: list[BaseCallback] = [EpisodeCountCallback()]
    calls_done = model.num_timesteps // model.n_envs
    checkpoints: RunCheckpointCallback | None = None
    if config.save_freq > 0:
        resumed_rng = None if training_state is None else training_state["rng"]
        save_freq = _calls(config.save_freq, model.n_envs)
        checkpoints = RunCheckpointCallback(folder, save_freq, verbose=verbose, resumed_rng=resumed_rng)
        callbacks.append(checkpoints)
    printer = PromptedRatioPrinter() if verbose >= 1 and PROMPTS[config.prompt] is not None else None
    evaluation = make_eval_callback(config, model, folder, verbose=min(verbose, 1), callback_after_eval=printer)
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
                progress_bar=progress,
            )
    except KeyboardInterrupt:
        model_file, buffer_file = checkpoint_paths(folder, model.num_timesteps)
        if checkpoints is None or checkpoints.interrupted_at is None:
            model.save(model_file)
            model.save_replay_buffer(buffer_file)
            prune_replay_buffers(folder, keep=model.num_timesteps)
        resumable = latest_checkpoint(folder)  # older than this step where the disk had no room (a warning said so)
        advice = (
            "no resume point to continue from"
            if resumable is None
            else f"continue from step {resumable.timesteps} with: marl train --resume {folder}"
        )
        print(f"marl: interrupted at step {model.num_timesteps}; saved {model_file}; {advice}", file=sys.stderr)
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


# ---- evaluation ------------------------------------------------------------------------------------------


def evaluate_run(
    model: Model, config: RunConfig, n_episodes: int, seed: int, controller: str = "utility"
) -> tuple[np.ndarray, np.ndarray]:
    """:return: Returns and lengths of ``n_episodes`` greedy episodes of a run's model from ``seed``."""
    return algorithm_entry(config.algo).evaluate(model, config, n_episodes, seed, controller)


def record_run_episode(model: Model, config: RunConfig, seed: int) -> list[np.ndarray]:
    """:return: The RGB frames of one greedy episode of a run's model from ``seed``."""
    return algorithm_entry(config.algo).record_episode(model, config, seed)
