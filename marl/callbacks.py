"""
Evaluation of the greedy utility policy on separate envs, and an SB3-compatible evaluation callback.

By default evaluation episodes never use the contextual predictor: the learned utility network is what
is measured. ``controller="collaborative"`` measures instead what acts during prompted training: the
predictor until the switch fires, then the utility network (reported apart, never in its place).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EventCallback

from marl.runner import ParallelRunner, batch_tasks
from sb3_ctx.envs.task import MultiAgentTask
from sb3_ctx.envs.vector import VecMultiAgentTask

#: Most eval envs stepped side by side; more episodes are played in rounds.
MAX_EVAL_ENVS = 32
#: Default eval seeds start this far from the training seed, so eval episodes differ from training ones.
EVAL_SEED_OFFSET = 100_000
#: What acts in evaluation episodes: the utility network alone, or the predictor then the utility network.
CONTROLLERS: tuple[str, ...] = ("utility", "collaborative")


def make_eval_runner(
    model: Any,
    env: str | MultiAgentTask | VecMultiAgentTask | None = None,
    n_envs: int = 1,
    controller: str = "utility",
) -> ParallelRunner:
    """
    A runner over separate eval envs that acts with ``model``'s controller.

    :param model: A :class:`~marl.algorithms.MultiAgentAlgorithm`.
    :param env: A task id (``n_envs`` envs made by the model's ``make_envs``), one env, a vec task, or ``None``
        for the model's own task.
    :param n_envs: Envs played side by side when ``env`` is a task id.
    :param controller: ``"utility"`` (never prompts) or ``"collaborative"`` (the model's trained
        predictor drives each episode until the switch fires).
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"Unknown controller {controller!r}; valid controllers are {list(CONTROLLERS)}")
    if env is None or isinstance(env, str):
        envs = model.make_envs(model.task_id if env is None else env, n_envs)
    else:
        envs = batch_tasks(env if isinstance(env, VecMultiAgentTask) else [env])
    if controller == "utility":
        return ParallelRunner(envs, model.controller)
    if model.prompter is None or not model.prompter.active:
        state = "was trained without prompting" if model.prompter is None else "has not trained its predictor yet"
        raise ValueError(
            f"The collaborative controller needs a trained predictor; this {type(model).__name__} model {state}"
        )
    return ParallelRunner(envs, model.controller, prompter=model.prompter.for_evaluation(envs.n_envs))


def run_evaluation(
    model: Any, runner: ParallelRunner, n_episodes: int, seed: int | None, deterministic: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """
    Play ``n_episodes`` evaluation episodes on ``runner``.

    :param model: The model whose controller acts.
    :param runner: From :func:`make_eval_runner`.
    :param n_episodes: Episodes to play.
    :param seed: Seed of the eval envs' first reset (the same seed replays the same start states).
    :param deterministic: Greedy actions; otherwise epsilon-greedy at the model's current exploration rate.
    :return: Undiscounted team returns ``[n_episodes]`` and episode lengths ``[n_episodes]``.
    """
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, int) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")
    epsilon = 0.0 if deterministic else model.exploration_rate
    rng = np.random.default_rng(seed)
    episodes = runner.collect_episodes(n_episodes, epsilon, rng, seed=seed)
    returns = np.array([episode.episode_return() for episode in episodes], dtype=np.float64)
    lengths = np.array([episode.length for episode in episodes], dtype=np.int64)
    return returns, lengths


def win_rate(runner: ParallelRunner, n_episodes: int) -> float | None:
    """
    :param runner: A runner that has just played ``n_episodes`` (:meth:`~marl.runner.ParallelRunner.collect_episodes`).
    :param n_episodes: How many.
    :return: The share of them won, where the task reports a win (SMAX's ``info["won"]``), else ``None``.
    """
    wins = getattr(runner, "episode_wins", [])
    return float(np.mean(wins)) if wins and len(wins) == n_episodes else None


def evaluate(
    model: Any,
    task_id: str | None = None,
    n_episodes: int = 20,
    seed: int | None = None,
    deterministic: bool = True,
    controller: str = "utility",
) -> tuple[np.ndarray, np.ndarray]:
    """
    Returns and lengths of greedy evaluation episodes on fresh envs (up to 32 played side by side).

    :param model: A :class:`~marl.algorithms.MultiAgentAlgorithm`.
    :param task_id: Task to evaluate on; the model's own when omitted.
    :param n_episodes: Episodes to play.
    :param seed: Seed of the eval envs (env ``i`` starts from ``seed + i``); ``None`` for unseeded.
    :param deterministic: Greedy actions (the default), else epsilon-greedy.
    :param controller: ``"utility"`` or ``"collaborative"`` (see :func:`make_eval_runner`).
    :return: Team returns ``[n_episodes]`` and lengths ``[n_episodes]``.
    """
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, int) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")
    runner = make_eval_runner(model, task_id, n_envs=min(n_episodes, MAX_EVAL_ENVS), controller=controller)
    return run_evaluation(model, runner, n_episodes, seed, deterministic)


class MultiAgentEvalCallback(EventCallback):
    """
    SB3's ``EvalCallback`` for the multi-agent algorithms: every ``eval_freq`` calls (vectorised steps),
    evaluate on separate envs and write ``evaluations.npz`` in the same format (``timesteps``,
    ``results [n_evals, n_episodes]``, ``ep_lengths``), log ``eval/mean_reward`` and
    ``eval/mean_ep_length``, and keep the best model. Where the task reports wins (SMAX), also log
    ``eval/win_rate`` and write ``win_rates [n_evals]``.

    Every evaluation replays the same eval seeds, so successive evaluations differ only by the policy.

    :param eval_env: Task id (default: the model's task; made as the model makes its envs), one env or a vec
        task to evaluate on.
    :param callback_on_new_best: Triggered when the mean return beats the best so far.
    :param callback_after_eval: Triggered after every evaluation.
    :param n_eval_episodes: Episodes per evaluation.
    :param eval_freq: Evaluate every this many calls; with ``n_envs`` envs a call is ``n_envs`` env steps.
    :param log_path: Folder for ``evaluations.npz`` (``None``: not written).
    :param best_model_save_path: Folder for ``best_model.zip`` (``None``: not saved).
    :param deterministic: Greedy evaluation.
    :param seed: Seed of the eval envs; default ``model.seed + 100000`` (unseeded if the model is).
    :param verbose: 1 prints each evaluation.
    """

    def __init__(
        self,
        eval_env: str | MultiAgentTask | VecMultiAgentTask | None = None,
        callback_on_new_best: BaseCallback | None = None,
        callback_after_eval: BaseCallback | None = None,
        n_eval_episodes: int = 20,
        eval_freq: int = 10_000,
        log_path: str | None = None,
        best_model_save_path: str | None = None,
        deterministic: bool = True,
        seed: int | None = None,
        verbose: int = 1,
    ) -> None:
        super().__init__(callback_after_eval, verbose=verbose)
        if isinstance(n_eval_episodes, bool) or not isinstance(n_eval_episodes, int) or n_eval_episodes < 1:
            raise ValueError(f"n_eval_episodes must be an integer >= 1, got {n_eval_episodes!r}")
        if isinstance(eval_freq, bool) or not isinstance(eval_freq, int) or eval_freq < 0:
            raise ValueError(f"eval_freq must be an integer >= 0 (0 disables), got {eval_freq!r}")
        self.eval_env = eval_env
        self.callback_on_new_best = callback_on_new_best
        if callback_on_new_best is not None:
            callback_on_new_best.parent = self
        self.n_eval_episodes = n_eval_episodes
        self.eval_freq = eval_freq
        self.log_path = None if log_path is None else os.path.join(log_path, "evaluations")
        self.best_model_save_path = best_model_save_path
        self.deterministic = deterministic
        self.seed = seed
        self.best_mean_reward = -np.inf
        self.last_mean_reward = -np.inf
        self.evaluations_timesteps: list[int] = []
        self.evaluations_results: list[list[float]] = []
        self.evaluations_length: list[list[int]] = []
        self.evaluations_win_rates: list[float] = []
        self.runner: ParallelRunner | None = None

    def _init_callback(self) -> None:
        if self.seed is None and self.model.seed is not None:
            self.seed = self.model.seed + EVAL_SEED_OFFSET
        self.runner = make_eval_runner(self.model, self.eval_env, n_envs=min(self.n_eval_episodes, MAX_EVAL_ENVS))
        if self.best_model_save_path is not None:
            os.makedirs(self.best_model_save_path, exist_ok=True)
        if self.log_path is not None:
            os.makedirs(os.path.dirname(self.log_path), exist_ok=True)
        if self.callback_on_new_best is not None:
            self.callback_on_new_best.init_callback(self.model)

    def _on_step(self) -> bool:
        if self.eval_freq == 0 or self.n_calls % self.eval_freq != 0:
            return True
        return self.evaluate_now()

    def evaluate_now(self) -> bool:
        """
        Run one evaluation now (also what the periodic trigger does).

        :return: False when a triggered child callback asks to stop training.
        """
        assert self.runner is not None, "init_callback must run before an evaluation"
        returns, lengths = run_evaluation(self.model, self.runner, self.n_eval_episodes, self.seed, self.deterministic)
        won = win_rate(self.runner, self.n_eval_episodes)
        if won is not None:
            self.evaluations_win_rates.append(won)
        if self.log_path is not None:
            self.evaluations_timesteps.append(self.num_timesteps)
            self.evaluations_results.append(returns.tolist())
            self.evaluations_length.append(lengths.tolist())
            wins: dict[str, Any] = {"win_rates": self.evaluations_win_rates} if self.evaluations_win_rates else {}
            np.savez(
                self.log_path,
                timesteps=self.evaluations_timesteps,
                results=self.evaluations_results,
                ep_lengths=self.evaluations_length,
                **wins,
            )
        mean_reward, std_reward = float(np.mean(returns)), float(np.std(returns))
        mean_length = float(np.mean(lengths))
        self.last_mean_reward = mean_reward
        prompter = getattr(self.model, "prompter", None)
        if prompter is not None and self.deterministic:
            prompter.record_evaluation(mean_reward)  # a roll-in curriculum follows the greedy policy
        if self.verbose >= 1:
            print(f"Eval num_timesteps={self.num_timesteps}, episode_reward={mean_reward:.2f} +/- {std_reward:.2f}")
            print(f"Episode length: {mean_length:.2f} +/- {float(np.std(lengths)):.2f}")
        self.logger.record("eval/mean_reward", mean_reward)
        self.logger.record("eval/mean_ep_length", mean_length)
        if won is not None:
            self.logger.record("eval/win_rate", won)
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        continue_training = True
        if mean_reward > self.best_mean_reward:
            if self.verbose >= 1:
                print("New best mean reward!")
            if self.best_model_save_path is not None:
                self.model.save(os.path.join(self.best_model_save_path, "best_model"))
            self.best_mean_reward = mean_reward
            if self.callback_on_new_best is not None:
                continue_training = self.callback_on_new_best.on_step()
        if self.callback is not None:
            continue_training = continue_training and self._on_event()
        return continue_training

    def update_child_locals(self, locals_: dict[str, Any]) -> None:
        """Pass the learner's locals on to the ``callback_after_eval`` child."""
        if self.callback is not None:
            self.callback.update_locals(locals_)
