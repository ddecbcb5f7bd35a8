"""
Where subnormal ("denormal") floats arise in a trained QMIX/VDN/IQL model's gradient steps, what they cost, and
what flushing them to zero (``torch.set_flush_denormal(True)``) changes in the numbers.

A saved model (e.g. a checkpoint of a ``scaling-50`` run) collects ``--episodes`` epsilon-greedy episodes
without training, then, for each of ``--updates`` sampled batches, one gradient step is taken twice from the
same state: with subnormals kept (IEEE, torch's default) and flushed to zero. Printed side by side: the CPU
seconds of each step (median), the subnormal values counted in the tensors saved for backward (activations), in
the parameters' gradients and in the optimiser's state, and how far the two steps' losses and updated
parameters are apart (largest difference relative to the parameter's own scale).

With ``--train-steps T``, the model then trains for ``T`` env steps twice, from a fresh load each time, with
subnormals kept throughout one process-wide pass and flushed throughout the other (collection included, as
``marl train --flush-denormals`` does): printed are the CPU seconds of each and whether the two end with
bit-identical parameters and optimiser state.

    python benchmarks/denormal_update.py results/scaling-50/raw/.../checkpoints/rl_model_250000_steps.zip \
        [--updates 5] [--train-steps 20000]
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch as th

from marl import MultiAgentAlgorithm


def subnormal_count(tensor: th.Tensor) -> int:
    """:return: How many entries of a floating tensor are subnormal (non-zero and below the smallest normal)."""
    if not tensor.is_floating_point():
        return 0
    tiny = th.finfo(tensor.dtype).tiny
    return int(((tensor != 0) & (tensor.abs() < tiny)).sum())


@contextmanager
def counting_saved_tensors(counts: dict[str, int]) -> Iterator[None]:
    """Count, under ``counts["activations"]``, the subnormals of every tensor autograd saves for backward."""

    def pack(tensor: th.Tensor) -> th.Tensor:
        counts["activations"] += subnormal_count(tensor.detach())
        return tensor

    with th.autograd.graph.saved_tensors_hooks(pack, lambda tensor: tensor):
        yield


def optimiser_subnormals(optimizer: th.optim.Optimizer) -> int:
    """:return: Subnormal entries in the optimiser's per-parameter state (Adam's moments)."""
    return sum(
        subnormal_count(value) for state in optimizer.state.values() for value in state.values() if th.is_tensor(value)
    )


def one_step(model: MultiAgentAlgorithm, batch: Any, flush: bool, count: bool) -> tuple[float, float, dict[str, int]]:
    """One gradient step: :return: its CPU seconds, its loss and (when ``count``) subnormal counts."""
    th.set_flush_denormal(flush)
    counts = {"activations": 0, "gradients": 0}
    learner = model.learner
    if count:
        # Counted in a separate, untimed pass over the same batch (the hooks cost more than the step).
        with counting_saved_tensors(counts):
            loss = learner.compute_td(batch).loss()[0]
        loss.backward()
        counts["gradients"] = sum(subnormal_count(param.grad) for param in learner.params if param.grad is not None)
        learner.optimizer.zero_grad(set_to_none=True)
    start = time.process_time()
    stats = learner.train(batch, model._episode_num)
    seconds = time.process_time() - start
    th.set_flush_denormal(False)
    return seconds, stats["loss"], counts


def collected_model(path: str, episodes: int) -> MultiAgentAlgorithm:
    """:return: The saved model after ``episodes`` epsilon-greedy episodes collected into its replay, untrained."""
    model = MultiAgentAlgorithm.load(path)
    learning_starts = model.learning_starts
    model.learning_starts = 2**62  # collect only: no gradient step while filling the replay
    model.learn(episodes * model.episode_limit, reset_num_timesteps=False)
    model.learning_starts = learning_starts
    return model


def trained_state(path: str, episodes: int, steps: int, flush: bool) -> tuple[float, int, list[th.Tensor]]:
    """
    Collect, then train ``steps`` env steps, all with subnormals flushed or kept.

    :return: CPU seconds of the training, gradient steps taken, and the parameters and optimiser state after.
    """
    th.set_flush_denormal(flush)
    model = collected_model(path, episodes)
    updates_before = model.learner.n_updates
    start = time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    seconds = time.process_time() - start
    th.set_flush_denormal(False)
    optimiser = [value for state in model.learner.optimizer.state.values() for value in state.values()]
    tensors = [param.detach().clone() for param in model.learner.params] + [v for v in optimiser if th.is_tensor(v)]
    return seconds, model.learner.n_updates - updates_before, tensors


def largest_relative_difference(first: list[th.Tensor], second: list[th.Tensor]) -> float:
    """:return: max over parameters of max|a - b| / max|a| (0 where a parameter is all zeros)."""
    worst = 0.0
    for a, b in zip(first, second):
        scale = float(a.abs().max())
        if scale > 0:
            worst = max(worst, float((a - b).abs().max()) / scale)
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", help="a model zip saved by marl (a run's model.zip or a checkpoint)")
    parser.add_argument("--episodes", type=int, default=64, help="episodes collected to sample batches from")
    parser.add_argument("--updates", type=int, default=5, help="batches, each stepped with and without flushing")
    parser.add_argument("--train-steps", type=int, default=0, help="env steps trained both ways (0: skip)")
    args = parser.parse_args()
    if not th.set_flush_denormal(True):
        raise SystemExit("this CPU does not support flushing denormals (torch.set_flush_denormal returned False)")
    th.set_flush_denormal(False)
    th.set_num_threads(1)

    model = collected_model(args.model, args.episodes)
    steps_before = model.num_timesteps - args.episodes * model.episode_limit
    print(
        f"{type(model).__name__} {model.task_id} at {steps_before} steps; {len(model.episode_storage)} episodes "
        f"collected; optimiser state subnormals: {optimiser_subnormals(model.learner.optimizer)}"
    )
    rng = np.random.default_rng(0)
    initial = copy.deepcopy(model.learner.state_dict())
    seconds: dict[bool, list[float]] = {False: [], True: []}
    rows = []
    for update in range(args.updates):
        batch = model.episode_storage.batch(model.episode_storage.sample_indices(model.batch_size, rng))
        results = {}
        for flush in (False, True):
            model.learner.load_state_dict(copy.deepcopy(initial))
            step_seconds, loss, counts = one_step(model, batch, flush, count=not flush)
            seconds[flush].append(step_seconds)
            results[flush] = (loss, [param.detach().clone() for param in model.learner.params], counts)
        (loss_kept, params_kept, counts), (loss_flushed, params_flushed, _) = results[False], results[True]
        rows.append(
            (
                update,
                seconds[False][-1],
                seconds[True][-1],
                counts["activations"],
                counts["gradients"],
                abs(loss_kept - loss_flushed) / max(abs(loss_kept), 1e-30),
                largest_relative_difference(params_kept, params_flushed),
            )
        )
    print(
        "| batch | CPU s kept | CPU s flushed | subnormal activations | subnormal gradients | loss rel. diff "
        "| params max rel. diff |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for row in rows:
        print(f"| {row[0]} | {row[1]:.3f} | {row[2]:.3f} | {row[3]} | {row[4]} | {row[5]:.1e} | {row[6]:.1e} |")
    kept, flushed = statistics.median(seconds[False]), statistics.median(seconds[True])
    print(f"\nmedian CPU s per step: kept {kept:.3f}, flushed {flushed:.3f}, ratio {kept / flushed:.2f}")
    if args.train_steps > 0:
        del model, initial
        kept_run = trained_state(args.model, args.episodes, args.train_steps, flush=False)
        flushed_run = trained_state(args.model, args.episodes, args.train_steps, flush=True)
        identical = all(th.equal(a, b) for a, b in zip(kept_run[2], flushed_run[2]))
        print(
            f"\n{args.train_steps} env steps of training ({kept_run[1]} gradient steps): CPU s kept {kept_run[0]:.1f}, "
            f"flushed {flushed_run[0]:.1f}, ratio {kept_run[0] / flushed_run[0]:.2f}; parameters and optimiser state "
            f"{'bit-identical' if identical else 'DIFFERENT'} "
            f"(largest relative difference {largest_relative_difference(kept_run[2], flushed_run[2]):.1e})"
        )


if __name__ == "__main__":
    main()
