"""
The single-agent learners of ``sb3_ctx`` (DRQN, PromptedDRQN) in the ``marl`` command line, so that the
paper's single-agent comparison runs into the same run folders as the multi-agent grid (``config.yml``,
``progress.csv``, ``evaluations.npz``, ``model.zip``, ``checkpoints/``).

They are SB3 algorithms: evaluation is SB3's ``EvalCallback`` and ``evaluate_policy`` on a gymnasium env,
the checkpoints SB3's own ``save`` and ``save_replay_buffer``. Three run settings beside the constructor's
arguments pick the envs (:data:`ENV_SETTINGS`): ``n_envs`` (``--n-envs``), ``env_backend``
(:data:`SINGLE_AGENT_BACKENDS`): gymnasium envs in SB3's ``DummyVecEnv`` (the default, as before the option existed),
or the task batch of :func:`~sb3_ctx.envs.vector.make_vec_task` as an SB3 ``VecEnv``
(:class:`~sb3_ctx.envs.vector.SingleAgentVecEnv`), which plays the same episodes; and ``env_kwargs``, the env's own
settings (``gym.make(env_id, **env_kwargs)``, as rl-zoo passes them), for training, evaluation and rendering alike.
Evaluation and rendering always use the gymnasium env.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, cast

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

from marl.zoo_config import keyword_stand_in, valid_hyperparameters
from sb3_ctx.common.checks import check_settings
from sb3_ctx.drqn import CARTPOLE_NO_VEL_ID, DRQN
from sb3_ctx.envs.gym_env import SINGLE_AGENT_TASKS
from sb3_ctx.envs.vector import SingleAgentVecEnv

#: The gymnasium ids ``sb3_ctx`` registers, on which the single-agent learners are trained.
SINGLE_AGENT_ENVS: tuple[str, ...] = (*SINGLE_AGENT_TASKS, CARTPOLE_NO_VEL_ID)
#: How a single-agent run steps its training envs: gymnasium envs in ``DummyVecEnv``, or a task batch
#: (``make_vec_task``'s numpy backend, or its loop over mpe2 envs) as one ``VecEnv`` (the suite's tasks only).
SINGLE_AGENT_BACKENDS: tuple[str, ...] = ("gymnasium", "vector", "mpe2")
#: The backend of a run whose config names none (every run made before the option existed).
DEFAULT_SINGLE_AGENT_BACKEND = "gymnasium"
#: Run settings of a single-agent run that are not constructor arguments: they build its envs.
ENV_SETTINGS = ("env_backend", "n_envs", "env_kwargs")


@dataclass(frozen=True)
class EnvSettings:
    """
    How a single-agent run builds its envs.

    :param env_id: The gymnasium id.
    :param backend: One of :data:`SINGLE_AGENT_BACKENDS` (training envs only).
    :param n_envs: Training envs stepped together.
    :param env_kwargs: The env's own settings, for every env of the run.
    """

    env_id: str
    backend: str = DEFAULT_SINGLE_AGENT_BACKEND
    n_envs: int = 1
    env_kwargs: dict[str, Any] = field(default_factory=dict)


def check_single_agent_env(algo: str, env_id: str) -> None:
    """Refuse an env id the single-agent learners are not trained on, naming the valid ones."""
    if env_id not in SINGLE_AGENT_ENVS:
        raise ValueError(
            f"--algo {algo} trains on a single-agent env, got {env_id!r}; valid: {', '.join(SINGLE_AGENT_ENVS)}"
        )


def single_agent_keywords(prompted: type[DRQN]) -> Callable[..., None]:
    """
    :param prompted: The prompted class of a single-agent learner.
    :return: A stand-in whose keyword arguments are what a zoo entry may set for it: the prompted class's
        constructor arguments (a superset of the plain one's) and :data:`ENV_SETTINGS`.
    """
    return keyword_stand_in([*valid_hyperparameters(prompted), *ENV_SETTINGS])


def split_env_settings(env_id: str, hyperparameters: dict[str, Any]) -> tuple[EnvSettings, dict[str, Any]]:
    """
    Validate a single-agent run's env settings and separate them from the constructor's arguments.

    :param env_id: The run's gymnasium id.
    :param hyperparameters: The run's hyperparameters (maybe with :data:`ENV_SETTINGS`).
    :return: The env settings and the constructor's arguments.
    :raises ValueError: An unknown backend, ``n_envs < 1``, ``env_kwargs`` neither None nor a mapping, or a task batch
        for an env that is not one of the suite's single-agent tasks; the message names the valid values.
    """
    kwargs = dict(hyperparameters)
    backend = kwargs.pop("env_backend", DEFAULT_SINGLE_AGENT_BACKEND)
    n_envs = kwargs.pop("n_envs", 1)
    env_kwargs = kwargs.pop("env_kwargs", None)
    check_settings("env_kwargs", env_kwargs)
    if not isinstance(backend, str) or backend not in SINGLE_AGENT_BACKENDS:
        raise ValueError(f"env_backend must be one of {list(SINGLE_AGENT_BACKENDS)}, got {backend!r}")
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
    if backend != DEFAULT_SINGLE_AGENT_BACKEND and env_id not in SINGLE_AGENT_TASKS:
        raise ValueError(
            f"env_backend {backend!r} steps the suite's tasks ({', '.join(SINGLE_AGENT_TASKS)}), not {env_id!r}; "
            f"use env_backend {DEFAULT_SINGLE_AGENT_BACKEND!r}"
        )
    return EnvSettings(env_id, backend, n_envs, dict(env_kwargs or {})), kwargs


def check_env_kwargs(settings: EnvSettings) -> None:
    """
    Build one env with the run's ``env_kwargs``, so that a setting the env does not take fails before the run starts.

    :raises ValueError: The env refuses them (the message says which env and which settings).
    """
    if not settings.env_kwargs:
        return
    try:
        gym.make(settings.env_id, **settings.env_kwargs).close()
    except TypeError as error:  # gymnasium's own envs refuse an unknown keyword this way
        raise ValueError(f"env_kwargs {settings.env_kwargs} do not fit {settings.env_id}: {error}") from None


def make_training_env(settings: EnvSettings) -> VecEnv:
    """
    :param settings: The run's env settings.
    :return: The envs, monitored for SB3's episode statistics (gymnasium: each in ``Monitor`` in a ``DummyVecEnv``,
        as SB3 wraps an env id itself). Seeding them with ``s`` (the model's seed) seeds env ``b`` with ``s + b``.
    """
    if settings.backend == DEFAULT_SINGLE_AGENT_BACKEND:
        return DummyVecEnv([lambda: Monitor(gym.make(settings.env_id, **settings.env_kwargs))] * settings.n_envs)
    return VecMonitor(
        SingleAgentVecEnv(settings.env_id, settings.n_envs, backend=settings.backend, **settings.env_kwargs)
    )


def seeded_env(settings: EnvSettings, seed: int) -> VecEnv:
    """:return: One monitored gymnasium env of the run in SB3's ``DummyVecEnv``; its next reset starts from ``seed``."""
    env = make_training_env(replace(settings, backend=DEFAULT_SINGLE_AGENT_BACKEND, n_envs=1))
    env.seed(seed)
    return env


class SeededEvalCallback(EvalCallback):
    """
    SB3's ``EvalCallback`` whose every evaluation replays the same episode seeds (as the multi-agent
    evaluation does), so successive evaluations differ only by the policy.

    :param settings: The run's env settings (the gymnasium id and its ``env_kwargs`` are evaluated on).
    :param seed: Seed of the first evaluation episode.
    :param kwargs: ``EvalCallback``'s other arguments.
    """

    def __init__(self, settings: EnvSettings, seed: int, **kwargs: Any) -> None:
        super().__init__(seeded_env(settings, seed), **kwargs)
        self.seed = seed

    def _init_callback(self) -> None:
        # Training on a task batch (VecMonitor over SingleAgentVecEnv) and evaluating on the gymnasium env is
        # meant (they play the same episodes; no normalising wrapper differs): SB3's type check would warn.
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
            super()._init_callback()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.seed)
        return super()._on_step()


def evaluate_single_agent(
    model: BaseAlgorithm, settings: EnvSettings, n_episodes: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """
    :return: Returns and lengths of ``n_episodes`` greedy episodes (SB3's ``evaluate_policy``) from ``seed``.
    """
    env = seeded_env(settings, seed)
    returns, lengths = evaluate_policy(model, env, n_eval_episodes=n_episodes, return_episode_rewards=True)
    return np.asarray(returns, dtype=np.float64), np.asarray(lengths, dtype=np.int64)


def record_single_agent_episode(model: BaseAlgorithm, settings: EnvSettings, seed: int) -> list[np.ndarray]:
    """:return: The RGB frames of one greedy episode from ``seed`` (the recurrent state carried along)."""
    env = gym.make(settings.env_id, **{**settings.env_kwargs, "render_mode": "rgb_array"})
    try:
        obs, _ = env.reset(seed=seed)
        frames = [cast(np.ndarray, env.render())]  # render_mode="rgb_array": one frame
        state, start, done = None, np.ones(1, dtype=bool), False
        while not done:
            action, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(int(np.asarray(action).item()))
            frames.append(cast(np.ndarray, env.render()))
            start, done = np.zeros(1, dtype=bool), terminated or truncated
    finally:
        env.close()
    return frames
