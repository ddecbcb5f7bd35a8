"""
The single-agent learners of ``sb3_ctx`` (DRQN, PromptedDRQN) in the ``marl`` command line, so that the
paper's single-agent comparison runs into the same run folders as the multi-agent grid (``config.yml``,
``progress.csv``, ``evaluations.npz``, ``model.zip``, ``checkpoints/``).

They are SB3 algorithms: evaluation is SB3's ``EvalCallback`` and ``evaluate_policy`` on a gymnasium env,
the checkpoints SB3's own ``save`` and ``save_replay_buffer``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from marl.callbacks import EVAL_SEED_OFFSET
from marl.run_folder import PROMPT_NONE, RunConfig
from sb3_ctx.drqn import CARTPOLE_NO_VEL_ID, DRQN, PromptedDRQN
from sb3_ctx.envs.gym_env import SINGLE_AGENT_TASKS

#: Single-agent algorithm name to its plain and its prompted class.
SINGLE_AGENT_ALGOS: dict[str, tuple[type[DRQN], type[PromptedDRQN]]] = {"drqn": (DRQN, PromptedDRQN)}
#: The gymnasium ids ``sb3_ctx`` registers, on which the single-agent learners are trained.
SINGLE_AGENT_ENVS: tuple[str, ...] = (*SINGLE_AGENT_TASKS, CARTPOLE_NO_VEL_ID)


def single_agent_class(algo: str, prompt: str) -> type[DRQN]:
    """
    :param algo: A key of :data:`SINGLE_AGENT_ALGOS`.
    :param prompt: ``"none"``, ``"tree"`` or ``"pool"``.
    :return: The plain class for ``"none"``, the prompted one otherwise.
    """
    plain, prompted = SINGLE_AGENT_ALGOS[algo]
    return plain if prompt == PROMPT_NONE else prompted


def check_single_agent_env(algo: str, env_id: str) -> None:
    """Refuse an env id the single-agent learners are not trained on, naming the valid ones."""
    if env_id not in SINGLE_AGENT_ENVS:
        raise ValueError(
            f"--algo {algo} trains on a single-agent env, got {env_id!r}; valid: {', '.join(SINGLE_AGENT_ENVS)}"
        )


def make_single_agent_model(config: RunConfig) -> DRQN:
    """:return: The new, untrained model a run config describes."""
    extra = {} if config.prompt == PROMPT_NONE else {"prompt": config.prompt}
    model_class = single_agent_class(config.algo, config.prompt)
    return model_class(config.env, seed=config.seed, device=config.device, **extra, **config.hyperparameters)


def load_single_agent_model(path: Path, config: RunConfig, device: str, train: bool = False) -> DRQN:
    """
    :param path: A model zip of the run.
    :param config: The run's settings.
    :param device: Torch device.
    :param train: Attach a training env (seeded as the run was), to continue learning.
    :return: The loaded model.
    """
    env = seeded_env(config.env, config.seed) if train else None
    return single_agent_class(config.algo, config.prompt).load(path, env=env, device=device)


def seeded_env(env_id: str, seed: int) -> DummyVecEnv:
    """:return: One monitored ``env_id`` in SB3's vectorised wrapper, whose next reset starts from ``seed``."""
    env = DummyVecEnv([lambda: Monitor(gym.make(env_id))])
    env.seed(seed)
    return env


class SeededEvalCallback(EvalCallback):
    """
    SB3's ``EvalCallback`` whose every evaluation replays the same episode seeds (as the multi-agent
    evaluation does), so successive evaluations differ only by the policy.

    :param env_id: The gymnasium id to evaluate on.
    :param seed: Seed of the first evaluation episode.
    :param kwargs: ``EvalCallback``'s other arguments.
    """

    def __init__(self, env_id: str, seed: int, **kwargs: Any) -> None:
        super().__init__(seeded_env(env_id, seed), **kwargs)
        self.seed = seed

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.seed)
        return super()._on_step()


def single_agent_eval_callback(
    config: RunConfig,
    folder: Path,
    verbose: int,
    callback_after_eval: BaseCallback | None = None,
    save_best: bool = True,
) -> SeededEvalCallback:
    """
    :param callback_after_eval: Run after every evaluation (it may stop training).
    :param save_best: Also keep the best model as ``best_model.zip``.
    :return: The run's periodic greedy evaluation, writing ``evaluations.npz``.
    """
    return SeededEvalCallback(
        config.env,
        seed=config.seed + EVAL_SEED_OFFSET,
        n_eval_episodes=config.eval_episodes,
        eval_freq=config.eval_freq,
        log_path=str(folder),
        best_model_save_path=str(folder) if save_best else None,
        deterministic=True,
        callback_after_eval=callback_after_eval,
        verbose=verbose,
    )


def evaluate_single_agent(model: BaseAlgorithm, env_id: str, n_episodes: int, seed: int) -> tuple[np.ndarray, ...]:
    """
    :return: Returns and lengths of ``n_episodes`` greedy episodes (SB3's ``evaluate_policy``) from ``seed``.
    """
    env = seeded_env(env_id, seed)
    returns, lengths = evaluate_policy(model, env, n_eval_episodes=n_episodes, return_episode_rewards=True)
    return np.asarray(returns, dtype=np.float64), np.asarray(lengths, dtype=np.int64)


def record_single_agent_episode(model: BaseAlgorithm, env_id: str, seed: int) -> list[np.ndarray]:
    """:return: The RGB frames of one greedy episode from ``seed`` (the recurrent state carried along)."""
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        obs, _ = env.reset(seed=seed)
        frames = [env.render()]
        state, start, done = None, np.ones(1, dtype=bool), False
        while not done:
            action, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(int(np.asarray(action).item()))
            frames.append(env.render())
            start, done = np.zeros(1, dtype=bool), terminated or truncated
    finally:
        env.close()
    return frames
