"""
Why a prompted run's switch hands over where it does: step by step, how far the predictor's expected next
observations are from the real ones, against the switch's threshold and against "nothing changes".

The saved model's predictor plays every step of ``--episodes`` episodes (an action it predicts that the task
masks is replaced by the learner's greedy one, as in training), whatever the switch would say. At each step the
script measures the distance the run's own switch uses (the paper's cosine distance, largest over agents, or our
calibrated one) between the predicted and the real next observations, and the same distance between the current
observations and the next ones, which a predictor that expects no change would score. It prints, per step, the
medians of both, the threshold, and the share of episodes in which the switch would still have the predictor
in control after that step.

::

    python benchmarks/switch_distances.py --model results/smax-paper-era/raw/qmix_tree/smax-3s5z/seed0/model.zip
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from marl.algorithms import MultiAgentAlgorithm
from sb3_ctx import make_task
from sb3_ctx.common.action_masks import is_available

#: Env seeds of the diagnostic episodes, away from the seeds that training and evaluation use.
EPISODE_SEED = 700_000


def episode_distances(
    model: MultiAgentAlgorithm, seed: int, steps: int
) -> tuple[list[float], list[float], list[float]]:
    """
    :return: The switch's distance of the predicted next observations, the same distance of the unchanged
        observations, and the switch's threshold, at each step of one episode played by the predictor (up to
        ``steps`` steps or the episode's end).
    """
    prompter = model.prompter
    assert prompter is not None
    task = make_task(model.task_id)
    obs, _, _ = task.reset(seed=seed)
    hidden = prompter.predictor.initial_hidden(1)
    q_hidden = model.controller.initial_hidden(1)
    last = np.full((1, task.n_agents), -1)
    predicted_distances, unchanged_distances, thresholds = [], [], []
    for t in range(steps):
        avail = task.avail_actions()[None] if task.has_action_masks else None
        actions, predicted, hidden = prompter.predictor.act(obs[None].astype(np.float32), hidden)
        q_values, q_hidden = model.controller.q_values(obs[None], last, q_hidden)
        if avail is not None:
            greedy = np.where(avail, q_values, -np.inf).argmax(axis=-1)
            actions = np.where(is_available(avail, actions), actions, greedy)
        next_obs, _, _, terminated, truncated, _ = task.step(actions[0])
        scheduled = prompter.switch.threshold(t + 1)
        metric = prompter.switch.metric
        distance, threshold = metric.measure(predicted, next_obs[None], scheduled)
        predicted_distances.append(float(distance[0]))
        unchanged_distances.append(float(metric.measure(obs[None], next_obs[None], scheduled)[0][0]))
        thresholds.append(float(np.asarray(threshold).reshape(-1)[0]))
        obs, last = next_obs, actions
        if terminated or truncated:
            break
    return predicted_distances, unchanged_distances, thresholds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, required=True, help="a prompted run's model.zip (or a checkpoint)")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--steps", type=int, default=10, help="steps per episode to measure (default 10)")
    parser.add_argument("--out", type=Path, help="also write the table as JSON")
    args = parser.parse_args()
    model = MultiAgentAlgorithm.load(args.model)
    if model.prompter is None:
        raise SystemExit(f"{args.model} is a plain run: it has no predictor and no switch")
    episodes = [episode_distances(model, EPISODE_SEED + e, args.steps) for e in range(args.episodes)]
    config = model.prompter.config
    print(
        f"{model.task_id}, {type(model).__name__}+{model.prompt}, switch {config.switch_distance} "
        f"(agents: {config.switch_agent_reduction}), {args.episodes} episodes; medians over the episodes"
    )
    print("| step | predicted vs real | unchanged vs real | threshold | still in control |")
    print("|---:|---:|---:|---:|---:|")
    rows = []
    in_control = np.ones(len(episodes), dtype=bool)
    for t in range(args.steps):
        alive = [i for i, (predicted, _, _) in enumerate(episodes) if len(predicted) > t]
        if not alive:
            break
        threshold = episodes[alive[0]][2][t]  # the switch's threshold depends on the step only
        predicted = np.array([episodes[i][0][t] for i in alive])
        unchanged = np.array([episodes[i][1][t] for i in alive])
        in_control[alive] &= predicted <= threshold
        row = {
            "step": t + 1,
            "predicted": float(np.median(predicted)),
            "unchanged": float(np.median(unchanged)),
            "threshold": threshold,
            "in_control": float(in_control[alive].mean()),
        }
        rows.append(row)
        print(
            f"| {row['step']} | {row['predicted']:.3f} | {row['unchanged']:.3f} | {threshold:.3f} | "
            f"{100 * row['in_control']:.0f} % |"
        )
    if args.out is not None:
        args.out.write_text(json.dumps({"model": str(args.model), "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
