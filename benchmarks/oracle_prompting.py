"""
The oracle row of the prompting research: prompting with good routes, as an upper bound.

A plain learner is trained first (the route source, ``--source-steps`` env steps; with ``--source heuristic``
the task family's hand-written heuristic instead, nothing trained), then each oracle run is a
prompted ``marl train`` run whose tree (or pool) is built, before its first step, from ``--route-episodes``
greedy episodes of that source policy instead of from its own replay buffer, and never rebuilt from the
buffer (``prompt_config.rebuild_interval`` past the budget; its own episodes are still inserted). Whatever
the oracle run does not gain over plain learning is not the route source's fault: it is the predictor, the
switch or what prompted data does to the value learner.

::

    python benchmarks/oracle_prompting.py --results results/prompting --seeds 0 1 2
    python benchmarks/oracle_prompting.py --results results/prompting-pays-lbf --task lbf-8x8-2p-2f-coop \
        --source heuristic --budget 100000 --eval-freq 5000 --params prompt_config.preset:ours

Writes ``<results>/oracle/source/`` (the trained plain run) and ``<results>/oracle/seed<k>/`` (run folders as
``marl train`` writes them: config.yml, progress.csv, evaluations.npz; ``oracle/<variant>/seed<k>/`` with
``--variant``), skipping what is already complete.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch as th

from marl.algorithms import MultiAgentAlgorithm
from marl.experiment import make_model, parse_params, resolve_run_config, run_training
from marl.run_folder import FINAL_MODEL_FILE, RunConfig, create_run_folder, read_evaluations, write_run_config
from sb3_ctx.envs.heuristics import make_heuristic
from sb3_ctx.prompting.trajectory import Route, Trajectory

# Route episodes are played on seeds no training or evaluation run uses.
ROUTE_SEED = 500_000


@dataclass(frozen=True)
class OracleRun:
    """
    One run of this benchmark: one thread, 20 evaluation episodes every ``eval_freq`` steps, no checkpoints.

    :param algo: Algorithm.
    :param task: Task id.
    :param prompt: Prompt kind.
    :param seed: Seed.
    :param steps: Env steps.
    :param root: Root of its run folder.
    :param params: ``--params`` items.
    :param eval_freq: Env steps between evaluations.
    """

    algo: str
    task: str
    prompt: str
    seed: int
    steps: int
    root: Path
    params: tuple[str, ...]
    eval_freq: int

    def config(self) -> RunConfig:
        """:return: Its run config, resolved as ``marl train`` resolves one."""
        return resolve_run_config(
            self.algo,
            self.task,
            prompt=self.prompt,
            seed=self.seed,
            n_timesteps=self.steps,
            params=parse_params(self.params),
            eval_freq=self.eval_freq,
            eval_episodes=20,
            save_freq=0,
        )


def run_folder(root: Path) -> Path | None:
    """:return: The one run folder under ``root`` that holds a final model, if any."""
    done = [path.parent for path in root.glob(f"*/*/{FINAL_MODEL_FILE}")]
    return done[0] if done else None


def greedy_episodes(model_path: Path, n_episodes: int, seed: int = ROUTE_SEED) -> list[Trajectory]:
    """:return: ``n_episodes`` greedy episodes of a trained multi-agent model, env seeds from ``seed`` on."""
    model = MultiAgentAlgorithm.load(model_path)
    return model.runner.collect_episodes(n_episodes, epsilon=0.0, rng=np.random.default_rng(0), seed=seed)


def heuristic_episodes(run: OracleRun, n_episodes: int, seed: int = ROUTE_SEED) -> list[Trajectory]:
    """:return: ``n_episodes`` episodes of ``run``'s task played by its family's heuristic, env seeds from ``seed``."""
    runner = make_model(run.config()).runner
    policy = make_heuristic(run.task)
    policy.reset(runner.num_envs)
    return runner.collect_episodes(n_episodes, epsilon=0.0, rng=np.random.default_rng(0), seed=seed, act=policy.act)


def train(run: OracleRun, routes: list[Trajectory] | None = None, pretrain_epochs: int = 0) -> Path:
    """
    Train one run in-process; with ``routes``, build the prompter's route source from them first, and with
    ``pretrain_epochs`` also fit the predictor on all of them (as whole-episode routes) before the first step.
    """
    config = run.config()
    model = make_model(config)
    if routes is not None:
        model.prompter.build(routes, routes)
    if routes is not None and pretrain_epochs > 0:
        model.prompter.predictor.fit([Route.from_trajectory(t) for t in routes], epochs=pretrain_epochs)
        model.prompter.predictor_trained = True
    folder = create_run_folder(run.root, config.algo, config.prompt, config.env)
    write_run_config(folder, config)
    if routes is not None:
        returns = [float(t.rewards.sum()) for t in routes]
        (folder / "oracle.json").write_text(json.dumps({"route_episodes": len(routes), "route_returns": returns}))
    status = run_training(model, config, folder)
    if status != 0:
        raise SystemExit(status)
    return folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, required=True, help="results folder (gets oracle/)")
    parser.add_argument("--algo", default="qmix")
    parser.add_argument("--task", default="spread-3")
    parser.add_argument("--prompt", default="tree", choices=["tree", "pool"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--budget", type=int, default=25_000, help="env steps of each oracle run")
    parser.add_argument(
        "--source",
        choices=["trained", "heuristic"],
        default="trained",
        help="the route source: a plain learner trained here, or the task family's heuristic (nothing trained)",
    )
    parser.add_argument("--source-steps", type=int, default=100_000, help="env steps of the route source's training")
    parser.add_argument("--source-seed", type=int, default=100)
    parser.add_argument("--route-episodes", type=int, default=400, help="greedy episodes that build the routes")
    parser.add_argument("--eval-freq", type=int, default=2500, help="the screen profile's evaluation schedule")
    parser.add_argument("--params", nargs="*", default=["prompt_config.preset:paper"], help="as marl train --params")
    parser.add_argument(
        "--pretrain-epochs",
        type=int,
        default=0,
        help="fit the predictor on every route episode for this many epochs before learning (0: the run's own rounds)",
    )
    parser.add_argument("--variant", help="name of a variant: its runs go to oracle/<variant>/seed<k> (same source)")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    th.set_num_threads(1)
    root = args.results / "oracle"
    source_root = root / "source"
    source_run = OracleRun(
        args.algo, args.task, "none", args.source_seed, args.source_steps, source_root, (), args.eval_freq
    )
    if args.source == "heuristic":
        routes = heuristic_episodes(source_run, args.route_episodes)
    else:
        source = run_folder(source_root) or train(source_run)
        source_eval = read_evaluations(source).results.mean(axis=1)
        print(f"oracle source {source}: final greedy return {source_eval[-1]:.2f}")
        routes = greedy_episodes(source / FINAL_MODEL_FILE, args.route_episodes)
    print(f"{len(routes)} route episodes, mean return {np.mean([t.rewards.sum() for t in routes]):.2f}")
    # Never rebuilt from the buffer within the budget: the routes stay the oracle's (plus inserted episodes).
    params = [*args.params, f"prompt_config.rebuild_interval:{10 * args.budget}"]
    for seed in args.seeds:
        seed_root = (root / args.variant if args.variant else root) / f"seed{seed}"
        if run_folder(seed_root) is not None:
            print(f"oracle seed {seed}: complete, skipped")
            continue
        run = OracleRun(args.algo, args.task, args.prompt, seed, args.budget, seed_root, tuple(params), args.eval_freq)
        folder = train(run, routes, args.pretrain_epochs)
        print(f"oracle seed {seed}: {folder}, evaluations {read_evaluations(folder).results.mean(axis=1).round(1)}")


if __name__ == "__main__":
    main()
