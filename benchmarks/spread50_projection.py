"""
What 1M env steps of plain QMIX on spread-50 cost on one core (the target: under one hour), projected
from parts measured in one process with one torch thread, at the ``scaling-50`` profile's settings (vector
backend, 8 envs, one gradient step per 8 episodes, 20 greedy evaluation episodes every 20k steps):

- setup: building the model (envs, networks, the empty replay);
- steady training: CPU seconds per 1k env steps once the replay's memory has been written (a replay of
  ``--small-replay`` episodes, filled before the timed windows; a gradient step samples 32 episodes at the same
  cost from any replay), split into learning (``QLearner.train``) and the rest (env, acting, storage);
- the first write of the paper's 5,000-episode replay (7.8 GB at N = 50; the kernel maps and zeroes each page
  the first time it is written): the extra CPU of adding an episode to a fresh row over adding it to a written
  one, measured on ``--fresh-episodes`` rows and scaled to 5,000;
- evaluation: one 20-episode greedy evaluation, times 50.

The projection is setup + first write + 1,000 x (CPU s per 1k steps) + 50 x evaluation. A ``scaling-50`` run's
own CPU time (``results/scaling-50/runs.csv``, 500k steps) checks it. Prints a markdown table.

    python benchmarks/spread50_projection.py [--window 10000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th

from marl import QMIX, evaluate
from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.prompting.trajectory import Trajectory

TASK = "spread-50"
#: The ``scaling-50`` profile's settings (zoo_configs/profiles/scaling-50.yml).
PROFILE_PARAMS: dict[str, Any] = {"n_envs": 8, "env_backend": "vector", "target_update_interval": 1600}
PAPER_REPLAY = 5000
EVALUATIONS_PER_MILLION = 50
EVAL_EPISODES = 20


def timed_learner(model: QMIX) -> list[float]:
    """Wrap ``model.learner.train`` so that each call appends its CPU seconds to the returned list."""
    seconds: list[float] = []
    train: Callable[..., dict[str, float]] = model.learner.train

    def timed_train(*args: Any, **kwargs: Any) -> dict[str, float]:
        start = time.process_time()
        stats = train(*args, **kwargs)
        seconds.append(time.process_time() - start)
        return stats

    model.learner.train = timed_train  # type: ignore[method-assign]
    return seconds


def steady_windows(model: QMIX, window: int, repeats: int) -> tuple[list[float], list[float]]:
    """:return: CPU seconds per 1k env steps of each timed window, in all and in learning alone."""
    learning = timed_learner(model)
    totals, learned = [], []
    for _ in range(repeats):
        learning.clear()
        start = time.process_time()
        model.learn(window, reset_num_timesteps=False)
        totals.append((time.process_time() - start) * 1000 / window)
        learned.append(sum(learning) * 1000 / window)
    return totals, learned


def first_write_seconds(model: QMIX, episodes: int) -> float:
    """:return: Extra CPU seconds per episode of adding to a never-written row of a replay shaped like the model's."""
    n_agents, obs_dim, limit = model.n_agents, model.obs_dim, model.episode_limit
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((limit + 1, n_agents, obs_dim)).astype(np.float32)
    episode = Trajectory(
        obs=obs,
        state=obs.reshape(limit + 1, -1),
        actions=rng.integers(0, 5, (limit, n_agents)),
        rewards=rng.standard_normal(limit).astype(np.float32),
        terminated=False,
    )
    storage = EpisodeStorage(episodes, limit, n_agents, obs_dim, n_agents * obs_dim, state_from_obs=True)
    passes = []
    for _ in range(2):  # the first pass writes fresh rows, the second the same rows again
        start = time.process_time()
        for _ in range(episodes):
            storage.add(episode)
        passes.append((time.process_time() - start) / episodes)
    return passes[0] - passes[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--window", type=int, default=10000, help="env steps per timed window")
    parser.add_argument("--repeats", type=int, default=3, help="timed windows (median reported)")
    parser.add_argument("--small-replay", type=int, default=400, help="replay episodes of the steady windows")
    parser.add_argument("--fresh-episodes", type=int, default=1000, help="rows of the first-write measurement")
    args = parser.parse_args()
    th.set_num_threads(1)
    before = os.getloadavg()

    start = time.process_time()
    model = QMIX(TASK, seed=0, buffer_size=args.small_replay, **PROFILE_PARAMS)
    setup = time.process_time() - start
    # Fill the small replay twice over, so the timed windows write only rows written before.
    model.learn(2 * args.small_replay * model.episode_limit)
    totals, learned = steady_windows(model, args.window, args.repeats)
    per_1k, learning_per_1k = statistics.median(totals), statistics.median(learned)

    start = time.process_time()
    evaluate(model, n_episodes=EVAL_EPISODES, seed=0)
    evaluation = time.process_time() - start
    first_write = first_write_seconds(model, args.fresh_episodes) * PAPER_REPLAY

    parts = {
        "setup": setup,
        f"first write of the {PAPER_REPLAY}-episode replay": first_write,
        "training, 1M steps": 1000 * per_1k,
        f"{EVALUATIONS_PER_MILLION} evaluations of {EVAL_EPISODES} episodes": EVALUATIONS_PER_MILLION * evaluation,
    }
    print("| part | CPU s | CPU min |")
    print("| --- | ---: | ---: |")
    for name, seconds in parts.items():
        print(f"| {name} | {seconds:.0f} | {seconds / 60:.1f} |")
    total = sum(parts.values())
    print(f"| **1M steps of plain QMIX, projected** | **{total:.0f}** | **{total / 60:.1f}** |")
    print(
        f"\nsteady training: {per_1k:.2f} CPU s per 1k steps (windows: {', '.join(f'{t:.2f}' for t in totals)}), "
        f"of which learning {learning_per_1k:.2f} ({learning_per_1k / per_1k:.0%}); "
        f"first write {first_write / PAPER_REPLAY * 1000:.1f} ms per episode; "
        f"one evaluation {evaluation:.1f} s"
    )
    after = os.getloadavg()
    print(f"load average before {before[0]:.2f}, after {after[0]:.2f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
