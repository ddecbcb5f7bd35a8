"""
What a decentralised spread-N learner has to find: a fixed convention, agent i always steering to landmark i
(both sit in fixed slots of every observation), against random and the matching heuristic of ``marl eval``.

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    print("| task | random | agent i to landmark i | matching heuristic | convention, % of the way |")
    print("|---|---:|---:|---:|---:|")
    for task in ("spread-3", "spread-5", "spread-10", "spread-20"):
        random, fixed, matching = (
            evaluate_scripted(policy, args.episodes).mean
            for policy in (RandomPolicy(task, seed=0), FixedAssignment(task), SpreadHeuristic(task))
        )
        share = 100 * (fixed - random) / (matching - random)
        print(f"| {task} | {random:.1f} | {fixed:.1f} | {matching:.1f} | {share:.0f} % |")


if __name__ == "__main__":
    main()
