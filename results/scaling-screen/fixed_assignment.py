"""
What a decentralised spread-N learner has to find: a fixed convention, agent i always steering to landmark i
(both sit in fixed slots of every observation), and two conventions that do not depend on the slots (steer to
the nearest landmark; steer to the nearest landmark that no other agent is nearer to), against random and the
matching heuristic of ``marl eval``. Each needs only the agent's own observation.

    python results/scaling-screen/fixed_assignment.py [--episodes 100]
"""

from __future__ import annotations

import argparse

import numpy as np

from sb3_ctx.envs.heuristics import RandomPolicy, SpreadHeuristic, evaluate_scripted, steer
from sb3_ctx.envs.vector.scenario import DEFAULT_SENSITIVITY


class FixedAssignment(SpreadHeuristic):
    """spread-N: agent i steers to landmark i for the whole episode, whatever the others do."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        to_landmarks = self.block(obs, "landmarks")  # [B, N, N, 2]: landmark k - agent i
        agents = np.arange(obs.shape[1])
        return steer(self.block(obs, "vel"), to_landmarks[:, agents, agents], DEFAULT_SENSITIVITY)


class NearestLandmark(SpreadHeuristic):
    """spread-N: every agent steers to the landmark nearest to it, whatever the others do."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        to_landmarks = self.block(obs, "landmarks")  # [B, N, N, 2]: landmark k - agent i
        nearest = np.linalg.norm(to_landmarks, axis=-1).argmin(axis=-1)
        to_target = np.take_along_axis(to_landmarks, nearest[:, :, None, None], axis=2)[:, :, 0]
        return steer(self.block(obs, "vel"), to_target, DEFAULT_SENSITIVITY)


class NearestUnclaimed(SpreadHeuristic):
    """spread-N: steer to the nearest landmark that no other agent is nearer to (the nearest one if none is)."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        to_landmarks = self.block(obs, "landmarks")  # [B, N, N, 2]: landmark k - agent i
        to_others = self.block(obs, "others")  # [B, N, N - 1, 2]: agent j - agent i
        mine = np.linalg.norm(to_landmarks, axis=-1)
        # Landmark k - agent j = (landmark k - agent i) - (agent j - agent i).
        theirs = np.linalg.norm(to_landmarks[:, :, None] - to_others[:, :, :, None], axis=-1).min(axis=2)
        cost = np.where(mine <= theirs, mine, mine + UNCLAIMED_PENALTY)
        target = cost.argmin(axis=-1)
        to_target = np.take_along_axis(to_landmarks, target[:, :, None, None], axis=2)[:, :, 0]
        return steer(self.block(obs, "vel"), to_target, DEFAULT_SENSITIVITY)


#: Added to the distance of a landmark that another agent is nearer to (larger than any distance in the arena).
UNCLAIMED_PENALTY = 100.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    conventions = {
        "agent i to landmark i": FixedAssignment,
        "nearest landmark": NearestLandmark,
        "nearest unclaimed landmark": NearestUnclaimed,
    }
    print(f"| task | random | {' | '.join(conventions)} | matching heuristic |")
    print("|---|---:|" + "---:|" * len(conventions) + "---:|")
    for task in ("spread-3", "spread-5", "spread-10", "spread-20"):
        random = evaluate_scripted(RandomPolicy(task, seed=0), args.episodes).mean
        matching = evaluate_scripted(SpreadHeuristic(task), args.episodes).mean
        cells = []
        for policy in conventions.values():
            mean = evaluate_scripted(policy(task), args.episodes).mean
            cells.append(f"{mean:.1f} ({100 * (mean - random) / (matching - random):.0f} %)")
        print(f"| {task} | {random:.1f} | {' | '.join(cells)} | {matching:.1f} |")


if __name__ == "__main__":
    main()
