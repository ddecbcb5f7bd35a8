"""
A uniformly random policy on the MPE task families and the single-agent spread-1: ``python -m sb3_ctx.envs.demo``.

Prints the mean team return (sum over agents and steps) and its std over a few seeded episodes.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

from sb3_ctx.envs.heuristics import random_task_returns

DEMO_TASKS = ("spread-3", "tag-3", "reference-2", "reference-5")
DEMO_GYM_TASKS = ("spread-1",)


def random_gym_returns(env_id: str, n_episodes: int, seed: int = 0) -> np.ndarray:
    """
    Returns of a uniformly random policy on a registered gymnasium id.

    :param env_id: e.g. ``"spread-1"``.
    :param n_episodes: Episodes, seeded ``seed, seed + 1, ...``.
    :param seed: First episode seed; it also seeds the action space.
    :return: float64 ``[n_episodes]``.
    """
    env = gym.make(env_id)
    env.action_space.seed(seed)
    returns = np.zeros(n_episodes)
    for episode in range(n_episodes):
        env.reset(seed=seed + episode)
        done = False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            returns[episode] += float(reward)
            done = terminated or truncated
    env.close()
    return returns


def main(argv: list[str] | None = None) -> None:
    """
    Print a markdown table of random-policy returns.

    :param argv: Command-line arguments (``--episodes``, ``--seed``).
    """
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10, help="episodes per task")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    args = parser.parse_args(argv)
    print(f"Random policy, team return over {args.episodes} episodes (mean ± std)\n")
    print("| task | return |\n|---|---|")
    for task_id in DEMO_TASKS:
        returns = random_task_returns(task_id, args.episodes, args.seed)
        print(f"| {task_id} | {returns.mean():.2f} ± {returns.std():.2f} |")
    for env_id in DEMO_GYM_TASKS:
        returns = random_gym_returns(env_id, args.episodes, args.seed)
        print(f"| {env_id} (gymnasium) | {returns.mean():.2f} ± {returns.std():.2f} |")


if __name__ == "__main__":
    main()
