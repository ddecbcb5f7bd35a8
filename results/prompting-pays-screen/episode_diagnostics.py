"""
Training-episode diagnostics of the prompting-pays screen, read from each run's last replay buffer (kept with
``marl bench --keep-replays``; the buffers themselves are not committed).

For every run: the share of training episodes that reach a reward (team return > 0) and their mean return, split
into episodes on which the predictor chose at least one action ("prompted") and the others ("own"), and both
together ("any"), per 5k-step window of the run. With ``prompt_data: separate`` the two kinds live in two buffers,
so their windows are each buffer's own step count, not the run's (only the "all" rows are comparable there).
The 5000 episodes of buffer capacity hold every episode of a 25k-step run (and of a 100k-step LBF run).

    python results/prompting-pays-screen/episode_diagnostics.py results/prompting-pays-screen
    python results/prompting-pays-screen/episode_diagnostics.py results/prompting-pays-lbf \
        --budget 100000 --window 25000
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

PRIOR = "prior_"


def episodes(archive: dict[str, np.ndarray], prefix: str = "") -> list[tuple[int, float, bool, float]]:
    """
    :return: ``(steps so far at its end, return, prompted, share of its agent-steps whose action the predictor
        chose)`` of every stored episode, in storage order.
    """
    if prefix + "lengths" not in archive:
        return []
    lengths = archive[prefix + "lengths"]
    rewards, prompted = archive[prefix + "rewards"], archive[prefix + "prompted"]
    ends = np.cumsum(lengths)
    return [
        (
            int(ends[i]),
            float(rewards[i, : lengths[i]].sum()),
            bool(prompted[i, : lengths[i]].any()),
            float(prompted[i, : lengths[i]].mean()),
        )
        for i in range(len(lengths))
    ]


def summarise(
    rows: list[tuple[int, float, bool, float]], budget: int, window_steps: int
) -> dict[str, dict[str, float]]:
    """Per window and kind: episodes, share with a reward, mean return, share of predictor-chosen actions."""
    cells: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for end, ret, prompted, chosen in rows:
        w = min(end - 1, budget - 1) // window_steps
        window = f"{w * window_steps // 1000}-{(w + 1) * window_steps // 1000}k"
        for kind in ("prompted" if prompted else "own", "any"):
            cells[f"{window} {kind}"].append((ret, chosen))
            cells[f"all {kind}"].append((ret, chosen))
    summary = {}
    for key, values in sorted(cells.items()):
        returns, chosen = np.array(values).T
        summary[key] = {
            "episodes": len(values),
            "rewarded_share": float(np.mean(returns > 0)),
            "mean_return": float(np.mean(returns)),
            "predictor_action_share": float(np.mean(chosen)),
        }
    return summary


def main(results: Path, budget: int, window_steps: int) -> None:
    out: dict[str, dict] = {}
    for buffer in sorted(results.glob(f"raw/**/checkpoints/rl_model_replay_buffer_{budget}_steps.pkl")):
        run = str(buffer.parent.parent.parent.relative_to(results / "raw"))
        with np.load(buffer) as data:
            archive = {name: data[name] for name in data.files}
        rows = episodes(archive) + episodes(archive, PRIOR)
        out[run] = summarise(rows, budget, window_steps)
    groups: dict[str, list[dict]] = defaultdict(list)
    for run, cells in out.items():
        groups[re.sub(r"/seed\d+/.*", "", run)].append(cells)
    means = {
        group: {
            key: {
                "seeds": len([c for c in runs if key in c]),
                "rewarded_share": float(np.mean([c[key]["rewarded_share"] for c in runs if key in c])),
                "mean_return": float(np.mean([c[key]["mean_return"] for c in runs if key in c])),
                "episodes": float(np.mean([c[key]["episodes"] for c in runs if key in c])),
                "predictor_action_share": float(np.mean([c[key]["predictor_action_share"] for c in runs if key in c])),
            }
            for key in sorted({k for c in runs for k in c})
        }
        for group, runs in groups.items()
    }
    path = results / "episode_diagnostics.json"
    path.write_text(json.dumps({"seed_means": means, "runs": out}, indent=1) + "\n")
    print(f"{len(out)} runs in {len(means)} groups -> {path}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--budget", type=int, default=25_000, help="the runs' env steps (their last replay buffer)")
    parser.add_argument("--window", type=int, default=5_000, help="env steps per window")
    args = parser.parse_args()
    main(args.results, args.budget, args.window)
