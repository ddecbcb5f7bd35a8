"""
The Optuna study behind ``marl tune``: one training run per trial, pruned on its evaluations, stored in the
tuning folder so that a second ``marl tune`` with the same settings continues it.

Layout of the folder ``DIR``: ``study.db`` (the study, SQLite, unless ``--storage`` names another database),
``trials/trial_<n>/<group>/<env>_1/`` (each trial a ``marl`` run folder: ``config.yml``, ``progress.csv``,
``evaluations.npz``; ``marl plot`` draws them) and ``best.yml`` (the best trial as a zoo config entry).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import torch as th
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from marl.experiment import make_eval_callback, make_model, nest_params, resolve_run_config, run_hyperparameters
from marl.registry import PROMPT_NONE
from marl.run_folder import EpisodeCountCallback, RunConfig, configure_run_logger, create_run_folder, write_run_config
from marl.tuning.spaces import suggest, with_tied_discount
from marl.zoo_config import conf_file
from sb3_ctx.common.files import write_atomically

STUDY_NAME = "marl-tune"
STUDY_FILE = "study.db"
BEST_FILE = "best.yml"
TRIALS_DIR = "trials"
#: Trials that finished, the ones ``--n-trials`` counts; FAIL (an exception, Ctrl-C) and RUNNING (a killed worker) not.
FINISHED = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
#: The median pruner compares trials only after this many finished ones, and only after a third of the budget.
PRUNER_STARTUP_TRIALS = 5
SETTINGS_ATTR = "settings"


@dataclass(frozen=True)
class TuneSettings:
    """
    What a study searches: the run every trial trains, but for the searched hyperparameters.

    :param algo: A ``marl train --algo`` choice.
    :param env: Task id (gymnasium id for DRQN).
    :param prompt: ``none``, ``tree`` or ``pool``; prompted studies also search ``prompt_config``.
    :param n_timesteps: Env steps per trial.
    :param seed: Seed of every trial's run (trials differ only by their hyperparameters) and of the sampler.
    :param eval_freq: Env steps between evaluations (each one a report to the pruner).
    :param eval_episodes: Episodes per evaluation.
    :param conf: The zoo config the unsearched hyperparameters come from (as ``config.yml`` names it).
    """

    algo: str
    env: str
    prompt: str
    n_timesteps: int
    seed: int
    eval_freq: int
    eval_episodes: int
    conf: str

    def to_dict(self) -> dict[str, Any]:
        """:return: A plain mapping (stored with the study, compared on a resume)."""
        return dataclasses.asdict(self)


def storage_url(folder: Path, storage: str | None) -> str:
    """:return: ``storage`` if given, else the SQLite file ``study.db`` in the tuning folder."""
    return storage if storage is not None else f"sqlite:///{(folder / STUDY_FILE).resolve()}"


def make_pruner(settings: TuneSettings) -> optuna.pruners.BasePruner:
    """:return: The median pruner, once ``PRUNER_STARTUP_TRIALS`` trials finished and after a third of the budget."""
    return optuna.pruners.MedianPruner(n_startup_trials=PRUNER_STARTUP_TRIALS, n_warmup_steps=settings.n_timesteps // 3)


def open_study(settings: TuneSettings, url: str) -> optuna.Study:
    """
    Create the study, or load the one ``url`` holds if it was made with the same settings.

    :raises ValueError: The stored study searched something else (naming what differs).
    """
    study = optuna.create_study(study_name=STUDY_NAME, storage=url, direction="maximize", load_if_exists=True)
    stored = study.user_attrs.get(SETTINGS_ATTR)
    if stored is None:
        study.set_user_attr(SETTINGS_ATTR, settings.to_dict())
    elif stored != settings.to_dict():
        differ = sorted(key for key, value in settings.to_dict().items() if stored.get(key) != value)
        shown = ", ".join(f"{key}={stored.get(key)!r} (now {getattr(settings, key)!r})" for key in differ)
        raise ValueError(f"the study in {url} was made with other settings: {shown}; use another -f folder")
    return study


def finished_trials(study: optuna.Study) -> int:
    """:return: The trials of the study that completed or were pruned."""
    return len(study.get_trials(deepcopy=False, states=FINISHED))


class TrialReporter(BaseCallback):
    """
    Run after each evaluation: reports the mean of the run's evaluation returns so far (the area under its
    learning curve, which rewards learning fast, not only the last point) and stops a pruned run.

    :param trial: The trial.
    """

    def __init__(self, trial: optuna.Trial) -> None:
        super().__init__()
        self.trial = trial
        self.value = -np.inf
        self.pruned = False

    def _on_step(self) -> bool:
        assert self.parent is not None, "TrialReporter is an evaluation callback's callback_after_eval"
        results = self.parent.evaluations_results  # type: ignore[attr-defined]
        self.value = float(np.mean([np.mean(returns) for returns in results]))
        self.trial.report(self.value, step=self.num_timesteps)
        self.pruned = self.trial.should_prune()
        return not self.pruned


def trial_config(settings: TuneSettings, params: dict[str, Any]) -> RunConfig:
    """
    :param settings: The study's settings.
    :param params: The trial's values by ``--params`` key.
    :return: The run config of a trial with these values (resolved as ``marl train --params`` resolves them).
    """
    return resolve_run_config(
        settings.algo,
        settings.env,
        prompt=settings.prompt,
        seed=settings.seed,
        n_timesteps=settings.n_timesteps,
        conf=settings.conf,
        params=params,
        eval_freq=settings.eval_freq,
        eval_episodes=settings.eval_episodes,
        save_freq=0,
    )


def base_max_depth(settings: TuneSettings) -> int:
    """:return: The task's ``prompt_config.max_depth`` before the search (0 for a plain study: nothing reads it)."""
    if settings.prompt == PROMPT_NONE:
        return 0
    return int(trial_config(settings, {}).hyperparameters["prompt_config"]["max_depth"])


def train_trial(trial: optuna.Trial, settings: TuneSettings, folder: Path) -> float:
    """
    The objective: train the trial's run in ``folder/trials/trial_<n>``, reporting every evaluation.

    :return: The mean evaluation return over the run.
    :raises optuna.TrialPruned: The pruner stopped it.
    """
    config = trial_config(settings, suggest(trial, settings.algo, settings.prompt, base_max_depth(settings)))
    trial_root = folder / TRIALS_DIR / f"trial_{trial.number}"
    run_folder = create_run_folder(trial_root, config.algo, config.prompt, config.env)
    write_run_config(run_folder, config)
    trial.set_user_attr("run_folder", run_folder.relative_to(folder).as_posix())
    model = make_model(config)
    model.set_logger(configure_run_logger(run_folder, stdout=False, append=False))
    reporter = TrialReporter(trial)
    evaluation = make_eval_callback(config, model, run_folder, verbose=0, callback_after_eval=reporter, save_best=False)
    assert evaluation is not None, "a trial evaluates (--eval-freq >= 1)"
    try:
        model.learn(config.n_timesteps, callback=[EpisodeCountCallback(), evaluation])
    finally:
        model.logger.close()
    if reporter.pruned:
        raise optuna.TrialPruned(f"pruned at step {model.num_timesteps} with {reporter.value:.2f}")
    if not np.isfinite(reporter.value):
        raise ValueError(f"trial {trial.number} never evaluated: -n {config.n_timesteps} < --eval-freq")
    return reporter.value


@dataclass(frozen=True)
class TrialBatch:
    """
    One worker's share of a study (a process of the pool or a Ray task).

    :param settings: The study's settings.
    :param folder: The tuning folder.
    :param url: The study's storage.
    :param n_trials: Trials to run.
    :param sampler_seed: Seed of the worker's TPE sampler.
    """

    settings: TuneSettings
    folder: str
    url: str
    n_trials: int
    sampler_seed: int


def run_trials(batch: TrialBatch) -> int:
    """:return: The trials run, after running a batch of the stored study on one thread."""
    th.set_num_threads(1)
    sampler = optuna.samplers.TPESampler(seed=batch.sampler_seed)
    pruner = make_pruner(batch.settings)
    study = optuna.load_study(study_name=STUDY_NAME, storage=batch.url, sampler=sampler, pruner=pruner)
    study.optimize(lambda trial: train_trial(trial, batch.settings, Path(batch.folder)), n_trials=batch.n_trials)
    return batch.n_trials


def best_entry(study: optuna.Study, settings: TuneSettings) -> dict[str, Any]:
    """
    :return: The best trial as a zoo config: ``{env: {n_timesteps, hyperparameters...}}``, every value resolved
        (the zoo config's, the trial's on top), so that ``marl train --conf best.yml`` trains that run. Its
        ``n_timesteps`` is the budget the trials ran (pass ``-n`` for a longer run).
    """
    best = study.best_trial
    hyperparameters, _ = run_hyperparameters(
        settings.algo,
        settings.env,
        settings.prompt,
        conf_file(settings.conf),
        nest_params(with_tied_discount(best.params, settings.prompt)),
    )
    return {settings.env: {"n_timesteps": settings.n_timesteps, **hyperparameters}}


def write_best_entry(study: optuna.Study, settings: TuneSettings, folder: Path) -> Path:
    """Write ``best.yml`` (atomically) with a header naming the study and its best trial; :return: its path."""
    best = study.best_trial
    header = (
        f"# marl tune: the best of {finished_trials(study)} finished trials (trial {best.number}, mean evaluation "
        f"return {best.value:.3f})\n# of {settings.algo} prompt={settings.prompt} on {settings.env}, "
        f"{settings.n_timesteps} steps per trial, seed {settings.seed}, base {settings.conf}.\n"
        f"#   marl train --algo {settings.algo} --env {settings.env} --prompt {settings.prompt} --conf <this file>"
        f" [-n STEPS: n_timesteps below is the trials' budget]\n"
    )
    text = header + yaml.safe_dump(best_entry(study, settings), sort_keys=False, default_flow_style=False)
    path = folder / BEST_FILE
    write_atomically(path, lambda handle: handle.write(text.encode()))
    return path
