"""
How well each prompted run's final predictor imitates good behaviour it never trained on.

The held-out routes are greedy episodes of the oracle source (``benchmarks/oracle_prompting.py``'s trained
plain learner) on env seeds no run used. For every prompted run under the results folder that still has its
``model.zip`` (the raw runs and the oracle runs), the predictor's action accuracy and next-observation MSE on
those routes go to ``<results>/predictor_held_out.json``, keyed by run folder; ``prompting_report.py`` shows them.

::

    python benchmarks/predictor_held_out.py --results results/prompting
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml
from oracle_prompting import greedy_episodes, run_folder

from marl.algorithms import MultiAgentAlgorithm
from marl.run_folder import FINAL_MODEL_FILE, PROMPT_NONE
from sb3_ctx.prompting.trajectory import Route

HELD_OUT_FILE = "predictor_held_out.json"
HELD_OUT_SEED = 600_000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=200, help="held-out greedy episodes of the oracle source")
    args = parser.parse_args()
    source = run_folder(args.results / "oracle" / "source")
    if source is None:
        raise SystemExit(f"no oracle source under {args.results}/oracle/source: run oracle_prompting.py first")
    routes = [
        Route.from_trajectory(t) for t in greedy_episodes(source / FINAL_MODEL_FILE, args.episodes, HELD_OUT_SEED)
    ]
    scores = {}
    for model_path in sorted(args.results.rglob(FINAL_MODEL_FILE)):
        folder = model_path.parent
        config = yaml.safe_load((folder / "config.yml").read_text())
        if config["prompt"] == PROMPT_NONE:
            continue
        model = MultiAgentAlgorithm.load(model_path)
        metrics = model.prompter.predictor.evaluate(routes)
        scores[str(folder.relative_to(args.results))] = {k: metrics[k] for k in ("action_accuracy", "obs_mse")}
    (args.results / HELD_OUT_FILE).write_text(json.dumps(scores, indent=1, sort_keys=True))
    print(f"{len(scores)} predictors scored on {len(routes)} held-out routes into {args.results / HELD_OUT_FILE}")


if __name__ == "__main__":
    main()
