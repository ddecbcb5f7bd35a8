"""
Evaluate the collaborative controller of every prompted run of a results folder, at each saved checkpoint.

::

    python benchmarks/collaborative.py --results results/quick

The collaborative controller is what acts in prompted training (paper Algorithm 1): the contextual predictor
drives each episode until the switch fires, then the utility network. The report shows its return only as a
second, labelled figure beside the utility policy's; ``marl report`` draws it from the file written
here, ``<results>/collaborative.json``. Each checkpoint is evaluated on the run's own evaluation seeds with
both controllers, so the utility column doubles as a check against the run's ``evaluations.npz``. Runs already
in the file with the same checkpoints are skipped, so the script resumes.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from marl.algorithms import MultiAgentAlgorithm
from marl.bench.aggregate import COLLABORATIVE_FILE
from marl.bench.plan import RunSpec, load_plan
from marl.bench.run_state import find_run_folder
from marl.callbacks import EVAL_SEED_OFFSET, MAX_EVAL_ENVS, make_eval_runner, run_evaluation
from marl.checkpointing import model_checkpoints
from marl.registry import ALGOS, PROMPT_NONE
from marl.run_folder import read_evaluations
from sb3_ctx.common.files import write_atomically


def eval_envs(episodes: int) -> int:
    """
    :return: The most envs (at most ``MAX_EVAL_ENVS``) that share ``episodes`` equally: with fixed-length
        episodes every env then ends its last episode at the same step, so the prompt statistics cover
        exactly the episodes whose returns are kept.
    """
    return max(n for n in range(1, min(episodes, MAX_EVAL_ENVS) + 1) if episodes % n == 0)


def evaluate_checkpoint(spec: RunSpec, path: Path, episodes: int) -> dict[str, float] | None:
    """
    Greedy returns of one checkpoint under both controllers, on the run's evaluation seeds.

    :param spec: The run.
    :param path: A checkpoint model zip.
    :param episodes: Episodes per controller.
    :return: ``utility`` and ``collaborative`` mean returns, and the share of the collaborative episodes'
        steps that the predictor drove (``prompted_ratio``) with its mean ``relay_step``; ``None`` when the
        checkpoint's predictor has not been trained yet.
    """
    model = MultiAgentAlgorithm.load(path)
    if not model.prompter.active:
        return None
    seed = spec.seed + EVAL_SEED_OFFSET
    n_envs = eval_envs(episodes)
    figures: dict[str, float] = {}
    for controller in ("utility", "collaborative"):
        runner = make_eval_runner(model, n_envs=n_envs, controller=controller)
        returns, _ = run_evaluation(model, runner, episodes, seed)
        figures[controller] = float(returns.mean())
    assert runner.prompter is not None
    stats = runner.prompter.pop_episode_stats()
    figures["prompted_ratio"] = float(np.mean([s.prompted_steps / s.length for s in stats]))
    figures["relay_step"] = float(np.mean([s.relay_step for s in stats]))
    return figures


def evaluate_run(spec: RunSpec, folder: Path, episodes: int) -> dict[str, Any] | None:
    """
    :param spec: A prompted run.
    :param folder: Its ``marl`` run folder.
    :param episodes: Episodes per controller and checkpoint.
    :return: Per checkpoint step with a trained predictor, both returns and the logged evaluation at that
        step (no steps when there is none).
    """
    logged = read_evaluations(folder)
    logged_at = {} if logged is None else dict(zip(logged.timesteps.tolist(), logged.results.mean(axis=1)))
    rows: dict[str, list[Any]] = {"steps": [], "utility": [], "collaborative": [], "logged_utility": []}
    rows.update(prompted_ratio=[], relay_step=[])
    for steps, path in model_checkpoints(folder):
        figures = evaluate_checkpoint(spec, path, episodes)
        if figures is None:
            continue
        rows["steps"].append(steps)
        rows["logged_utility"].append(logged_at.get(steps))
        for key, value in figures.items():
            rows[key].append(value)
    return rows


def prompted_runs(results: Path, only: Sequence[str]) -> list[tuple[RunSpec, Path]]:
    """:return: The main grid's prompted multi-agent runs that have a run folder, with those folders."""
    plan = load_plan(results)
    main_grid = {run_id for ids in plan.methods.values() for run_id in ids}
    found = []
    for spec in plan.runs:
        # The single-agent learners have no collaborative evaluation (their predictor acts in training only).
        if spec.run_id not in main_grid or spec.prompt == PROMPT_NONE or not ALGOS[spec.algo].multi_agent:
            continue
        if only and not any(text in spec.run_id for text in only):
            continue
        folder = find_run_folder(results / spec.root, spec.task)
        if folder is not None:
            found.append((spec, folder))
    return found


def main(argv: list[str] | None = None) -> int:
    """
    :param argv: Arguments (``sys.argv[1:]`` when omitted).
    :return: Exit status.
    """
    parser = argparse.ArgumentParser(description="Evaluate the collaborative controller of a results folder's runs.")
    parser.add_argument("--results", required=True, help="results folder of marl bench")
    parser.add_argument("--episodes", type=int, help="episodes per point (default: the profile's eval_episodes)")
    parser.add_argument("--only", nargs="+", default=[], metavar="TEXT", help="runs whose id contains any TEXT")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    results = Path(args.results)
    try:
        episodes = args.episodes if args.episodes is not None else load_plan(results).profile.eval_episodes
        if episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {episodes}")
        out = results / COLLABORATIVE_FILE
        data: dict[str, Any] = json.loads(out.read_text()) if out.is_file() else {}
        written = 0
        for spec, folder in prompted_runs(results, args.only):
            checkpoints = [steps for steps, _ in model_checkpoints(folder)]
            done = data.get(spec.run_id, {})
            if done.get("checkpoints") == checkpoints and done.get("episodes") == episodes:
                continue
            rows = evaluate_run(spec, folder, episodes)
            # Recorded even without a trained checkpoint, so the next invocation does not load them again.
            data[spec.run_id] = {"episodes": episodes, "checkpoints": checkpoints, **rows}
            text = json.dumps(data, indent=1, sort_keys=True) + "\n"
            write_atomically(out, lambda handle, text=text: handle.write(text.encode()))
            written += 1
            if not rows["steps"]:
                print(f"{spec.run_id}: no checkpoint with a trained predictor")
                continue
            print(
                f"{spec.run_id}: at {rows['steps'][-1]} steps utility {rows['utility'][-1]:.2f}, "
                f"collaborative {rows['collaborative'][-1]:.2f} (prompted-step ratio {rows['prompted_ratio'][-1]:.2f})"
            )
    except (ValueError, OSError) as error:
        print(f"collaborative: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({written} runs evaluated)" if written else "nothing new to evaluate")
    return 0


if __name__ == "__main__":
    sys.exit(main())
