"""
What the value learner believes at the steps the predictor chose, against the steps it chose itself.

For every finished run of a results set whose last replay buffer was kept (``marl bench --keep-replays``), the
final model is loaded and its agent network unrolled over every stored training episode. Per run and kind of
agent-step (``prompted``: the predictor chose the agent's action; ``own``: epsilon-greedy or the warm-up):

- ``untaken_gap``: the best available untaken action's utility minus the taken action's, ``max_{a != a_t} Q_i(a)
  - Q_i(a_t)``; above 0 the learner ranks an action it was not shown above the one it was (what DQfD's margin
  loss pushes below ``-margin`` on the predictor's steps);
- ``greedy_agrees``: the share of agent-steps whose taken action is the utility's greedy one;
- ``q_minus_return`` (mixing learners): ``Q_tot(s_t, a_t)`` minus the discounted return-to-go the episode
  actually collected from ``t``, in the learner's reward scale (standardised rewards rescaled as its value
  bound does), on the episodes that ended by termination only (a truncated episode's value runs past the limit,
  so its own return-to-go understates it); above 0 is over-estimation.

::

    python benchmarks/q_diagnostics.py results/prompting-pays-lbf

Writes ``<results>/q_diagnostics.json`` (per run and the seed means per run group) and prints the seed means.
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch as th

from marl.algorithms import MultiAgentAlgorithm
from marl.learners import standardised_returns
from sb3_ctx.common.episode_storage import EpisodeBatch, EpisodeStorage

#: Episodes unrolled at once.
CHUNK = 64


def returns_to_go(rewards: np.ndarray, filled: np.ndarray, gamma: float) -> np.ndarray:
    """:return: ``[batch, time]`` discounted returns-to-go of the real steps (padding counts zero)."""
    out = np.zeros(rewards.shape, dtype=np.float64)
    running = np.zeros(rewards.shape[0])
    for t in reversed(range(rewards.shape[1])):
        running = np.where(filled[:, t], rewards[:, t] + gamma * running, 0.0)
        out[:, t] = running
    return out


def batch_figures(model: MultiAgentAlgorithm, batch: EpisodeBatch) -> dict[str, list[np.ndarray]]:
    """Per kind, the untaken gaps and greedy agreements of the batch's agent-steps, and Q_tot - G of its steps."""
    learner, controller = model.learner, model.learner.controller
    obs = th.as_tensor(batch.obs).transpose(0, 1)
    actions = th.as_tensor(batch.actions).transpose(0, 1)
    with th.no_grad():
        terms = learner.compute_td(batch)
        q = controller.unroll(controller.sequence_inputs(obs, actions))
    steps, size, n_agents = actions.shape
    q = q.view(steps + 1, size, n_agents, -1)[:-1].transpose(0, 1).numpy()  # [batch, T, agents, actions]
    if batch.avail_actions is not None:
        q = np.where(batch.avail_actions[:, :-1], q, -np.inf)
    taken = np.take_along_axis(q, batch.actions[..., None], axis=-1)[..., 0]
    others = q.copy()
    np.put_along_axis(others, batch.actions[..., None], -np.inf, axis=-1)
    gap = others.max(axis=-1) - taken
    agrees = q.argmax(axis=-1) == batch.actions
    filled = batch.filled[..., None].repeat(n_agents, axis=-1)
    prompted = np.zeros_like(filled) if batch.prompted is None else batch.prompted & filled
    figures: dict[str, list[np.ndarray]] = defaultdict(list)
    for kind, where in (("prompted", prompted), ("own", filled & ~prompted)):
        finite = where & np.isfinite(gap)
        figures[f"{kind}/untaken_gap"].append(gap[finite])
        figures[f"{kind}/greedy_agrees"].append(agrees[where].astype(np.float64))
    if model.learner.mixer is not None:
        q_tot = terms.chosen.transpose(0, 1).numpy()
        returns = returns_to_go(batch.rewards.astype(np.float64), batch.filled, learner.gamma)
        if learner.reward_rms is not None:
            mean, std = float(learner.reward_rms.mean), float(np.sqrt(learner.reward_rms.var + 1e-8))
            returns = standardised_returns(returns, batch.filled, mean, std, learner.gamma)
        ended = batch.filled & batch.terminated.any(axis=1, keepdims=True)
        team_prompted = prompted.any(axis=-1)
        for kind, where in (("prompted", ended & team_prompted), ("own", ended & ~team_prompted)):
            figures[f"{kind}/q_minus_return"].append((q_tot - returns)[where])
    return figures


def run_figures(model: MultiAgentAlgorithm) -> dict[str, float]:
    """:return: Each figure's mean over every stored episode of every buffer of ``model`` (and its count)."""
    figures: dict[str, list[np.ndarray]] = defaultdict(list)
    storage: EpisodeStorage
    for storage in model.episode_storages:
        for start in range(0, len(storage), CHUNK):
            rows = np.arange(start, min(start + CHUNK, len(storage)))
            for name, values in batch_figures(model, storage.batch(rows)).items():
                figures[name].extend(values)
    out = {}
    for name, parts in sorted(figures.items()):
        values = np.concatenate(parts) if parts else np.empty(0)
        out[name] = float(values.mean()) if len(values) else float("nan")
        out[f"{name}_n"] = len(values)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="a results set whose runs kept their last replay buffer")
    args = parser.parse_args()
    th.set_num_threads(1)
    runs: dict[str, dict[str, float]] = {}
    for buffer in sorted(args.results.glob("raw/**/checkpoints/rl_model_replay_buffer_*_steps.pkl")):
        folder = buffer.parent.parent
        if not (folder / "model.zip").exists():
            continue
        model = MultiAgentAlgorithm.load(folder / "model.zip")
        model.load_replay_buffer(buffer)
        runs[str(folder.relative_to(args.results / "raw"))] = run_figures(model)
    groups: dict[str, list[dict[str, float]]] = defaultdict(list)
    for run, figures in runs.items():
        groups[re.sub(r"/seed\d+$", "", run)].append(figures)
    means = {
        group: {name: float(np.nanmean([f[name] for f in members])) for name in members[0] if not name.endswith("_n")}
        for group, members in groups.items()
    }
    path = args.results / "q_diagnostics.json"
    path.write_text(json.dumps({"seed_means": means, "runs": runs}, indent=1) + "\n")
    for group, figures in means.items():
        print(group, {name: round(value, 3) for name, value in figures.items()})
    print(f"{len(runs)} runs in {len(means)} groups -> {path}")


if __name__ == "__main__":
    main()
