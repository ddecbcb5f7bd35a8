"""The models and envs the SB3 conformance tests share: tiny DRQN and PromptedDRQN on the single-agent Spread."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from sb3_ctx.drqn import DRQN, PromptedDRQN

#: The task SB3's IdentityEnv stands in for: one agent, Box observations, Discrete actions, 25-step episodes.
ENV_ID = "spread-1"
EPISODE_LIMIT = 25
#: A few hundred steps of training at most: every model here learns in well under a second per 100 steps.
FAST: dict[str, Any] = dict(
    learning_starts=25,
    buffer_size=2_500,
    batch_size=4,
    sequence_length=8,
    train_freq=4,
    policy_kwargs=dict(hidden_dim=16),
    seed=0,
    device="cpu",
)
#: The prompter's lifecycle within a hundred steps (a route source after 2 episodes, the predictor every 25 steps).
FAST_PROMPT: dict[str, Any] = dict(
    warmup_episodes=2, predictor_train_interval=25, build_trajectories=4, cluster_trajectories=4, n_routes=2
)
MODEL_CLASSES = [DRQN, PromptedDRQN]


def make_model(model_class: type[DRQN], env: Any = ENV_ID, **kwargs: Any) -> DRQN:
    """A tiny model of ``model_class`` in SB3's argument order (policy, env)."""
    extra = {"prompt": "pool", "prompt_config": FAST_PROMPT} if model_class is PromptedDRQN else {}
    return model_class("MlpGruPolicy", env, **{**FAST, **extra, **kwargs})


def rollout_observations(env: VecEnv, n_steps: int = 10, seed: int = 0) -> np.ndarray:
    """``[n_steps * n_envs, obs_dim]`` observations of random play (SB3's test_save_load probe)."""
    env.seed(seed)
    env.reset()
    env.action_space.seed(seed)
    actions = [np.array([env.action_space.sample() for _ in range(env.num_envs)]) for _ in range(n_steps)]
    return np.concatenate([env.step(action)[0] for action in actions], axis=0)


def greedy_actions(model: DRQN, observations: np.ndarray) -> np.ndarray:
    """The model's greedy actions for a batch of first-step observations (each from a zero state)."""
    actions, _ = model.predict(observations, episode_start=np.ones(len(observations), bool), deterministic=True)
    return actions
