"""
Recorded episodes of the suite's tasks: what a task id means, kept across mpe2 releases.

``python tests/golden_episodes.py`` re-records ``tests/data/golden_episodes.npz`` with the installed mpe2;
the committed file was recorded with mpe2 1.1.1, the release the committed results were made with, and
``tests/test_mpe2_versions.py`` replays it against whichever release is installed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sb3_ctx.envs import make_task

GOLDEN_FILE = Path(__file__).parent / "data" / "golden_episodes.npz"
TASKS = ("spread-3", "spread-10", "tag-3", "reference-2", "reference-5")
SEEDS = (0, 7)
STEPS = 25


def episode_actions(task_id: str, seed: int, n_agents: int, n_actions: int) -> np.ndarray:
    """:return: int64 ``[STEPS, n_agents]`` uniform random actions, a fixed function of task and seed."""
    rng = np.random.default_rng([seed, len(task_id), sum(map(ord, task_id))])
    return rng.integers(0, n_actions, size=(STEPS, n_agents))


def play_episode(task_id: str, seed: int) -> dict[str, np.ndarray]:
    """
    Play one recorded episode.

    :return: ``actions``, ``obs`` ``[STEPS + 1, n, d]``, ``state`` ``[STEPS + 1, S]``, ``rewards`` ``[STEPS]``
        and ``ends`` ``[STEPS, 2]`` (terminated, truncated).
    """
    task = make_task(task_id, render_mode=None)
    obs, state, _ = task.reset(seed=seed)
    actions = episode_actions(task_id, seed, task.n_agents, task.n_actions)
    all_obs, all_states, rewards, ends = [obs], [state], [], []
    for joint in actions:
        obs, state, reward, terminated, truncated, _ = task.step(joint)
        all_obs.append(obs)
        all_states.append(state)
        rewards.append(reward)
        ends.append((terminated, truncated))
    task.close()
    return {
        "actions": actions,
        "obs": np.stack(all_obs),
        "state": np.stack(all_states),
        "rewards": np.array(rewards),
        "ends": np.array(ends),
    }


def record(path: Path = GOLDEN_FILE) -> None:
    """Record every (task, seed) episode into one ``.npz``, keys ``"<task>/<seed>/<field>"``."""
    arrays = {
        f"{task_id}/{seed}/{field}": value
        for task_id in TASKS
        for seed in SEEDS
        for field, value in play_episode(task_id, seed).items()
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)


if __name__ == "__main__":
    record()
    print(f"recorded {len(TASKS) * len(SEEDS)} episodes into {GOLDEN_FILE}")
