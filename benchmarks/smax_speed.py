"""
SMAX joint env steps per CPU second with random available actions. Run ``python benchmarks/smax_speed.py``
(needs ``pip install sb3-ctx[smax]``); prints a markdown table.

Ours is :func:`~sb3_ctx.envs.make_vec_task` on ``smax-MAP`` with 1, 8 and 64 envs (one jitted, vmapped call
per step, numpy out, automatic resets); the reference is JaxMARL's ``HeuristicEnemySMAX`` as its docs use it,
one env stepped in a Python loop (``env.step``, which resets itself, and ``env.get_avail_actions``). A step of
``n`` envs counts ``n``. Both sides draw each agent's action uniformly among its available ones with the same
numpy code and compile before the clock starts; runs alternate between what is compared, and the time is
process CPU time (all of jax's threads), so other load on a shared machine falls on all alike.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np
from machine_load import load_average  # a sibling module: this folder is on sys.path when run as a script

from sb3_ctx.envs import make_vec_task

N_ENVS = (1, 8, 64)
DEFAULT_MAPS = ("3m", "3s_vs_5z", "3s5z_vs_3s6z")


def random_available(rng: np.random.Generator, avail: np.ndarray) -> np.ndarray:
    """:return: For each row of ``avail [..., n_actions]``, a uniformly random action among its ones."""
    counts = avail.sum(axis=-1)
    rank = (rng.random(counts.shape) * counts).astype(np.int64)
    return (np.cumsum(avail, axis=-1) <= rank[..., None]).sum(axis=-1)


class JaxmarlLoop:
    """JaxMARL's own env, stepped one env at a time from Python, as its tutorials do."""

    def __init__(self, map_name: str, seed: int) -> None:
        import jax
        from jaxmarl.environments.smax import HeuristicEnemySMAX, map_name_to_scenario

        self.jax = jax
        self.env = HeuristicEnemySMAX(scenario=map_name_to_scenario(map_name))
        self.key = jax.random.PRNGKey(seed)
        self.key, reset_key = jax.random.split(self.key)
        _, self.state = self.env.reset(reset_key)

    def avail(self) -> np.ndarray:
        masks = self.env.get_avail_actions(self.state)
        return np.stack([np.asarray(masks[agent]) for agent in self.env.agents])

    def step(self, actions: np.ndarray) -> Any:
        self.key, step_key = self.jax.random.split(self.key)
        joint = {agent: actions[i] for i, agent in enumerate(self.env.agents)}
        obs, self.state, rewards, dones, _ = self.env.step(step_key, self.state, joint)
        return self.jax.block_until_ready((obs, rewards, dones))


def _time_loop(loop: JaxmarlLoop, rng: np.random.Generator, steps: int) -> float:
    start = time.process_time()
    for _ in range(steps):
        loop.step(random_available(rng, loop.avail()))
    return time.process_time() - start


def _time_batch(vec: Any, rng: np.random.Generator, steps: int) -> float:
    start = time.process_time()
    for _ in range(steps):
        vec.step(random_available(rng, vec.avail_actions()))
    return time.process_time() - start


def measure(map_name: str, steps: int, runs: int, seed: int = 0) -> tuple[float, dict[int, float]]:
    """
    :param map_name: A SMAX map, e.g. ``"3m"``.
    :param steps: Steps per run of each (batched steps for ours).
    :param runs: Runs (the median is reported).
    :param seed: Seeds the envs and the actions.
    :return: ``(jaxmarl_steps_per_s, {n_envs: our_steps_per_s})``.
    """
    rng = np.random.default_rng(seed)
    batches = {n: make_vec_task(f"smax-{map_name}", n) for n in N_ENVS}  # first: it imports jaxmarl quietly
    loop = JaxmarlLoop(map_name, seed)
    for vec in batches.values():
        vec.reset(seed=seed)
    _time_loop(loop, rng, 2)  # compile outside the clock
    for vec in batches.values():
        _time_batch(vec, rng, 2)  # the restart after an episode end compiles on the first end, within a run
    loop_rates: list[float] = []
    our_rates: dict[int, list[float]] = {n: [] for n in N_ENVS}
    for _ in range(runs):
        loop_rates.append(steps / _time_loop(loop, rng, steps))
        for n, vec in batches.items():
            our_rates[n].append(n * steps / _time_batch(vec, rng, steps))
    return statistics.median(loop_rates), {n: statistics.median(rates) for n, rates in our_rates.items()}


def main(argv: list[str] | None = None) -> None:
    """
    Print the table.

    :param argv: Command-line arguments (``--maps``, ``--steps``, ``--runs``).
    """
    parser = argparse.ArgumentParser(description="SMAX speed: make_vec_task (jax vmap) vs JaxMARL's env in a loop")
    parser.add_argument("--maps", nargs="+", default=list(DEFAULT_MAPS), help="SMAX maps")
    parser.add_argument("--steps", type=int, default=300, help="steps per run of each")
    parser.add_argument("--runs", type=int, default=3, help="runs of each; the median is reported")
    args = parser.parse_args(argv)
    print(f"SMAX joint steps per CPU second, random available actions, median of {args.runs} runs; {load_average()}\n")
    ours = " | ".join(f"ours x{n}" for n in N_ENVS)
    ratios = " | ".join(f"x{n} / jaxmarl" for n in N_ENVS)
    print(f"| map | jaxmarl loop | {ours} | {ratios} |")
    print("|---|---:|" + "---:|" * (2 * len(N_ENVS)))
    for map_name in args.maps:
        loop_rate, our_rate = measure(map_name, args.steps, args.runs)
        rates = " | ".join(f"{our_rate[n]:,.0f}" for n in N_ENVS)
        gains = " | ".join(f"{our_rate[n] / loop_rate:.1f}" for n in N_ENVS)
        print(f"| smax-{map_name} | {loop_rate:,.0f} | {rates} | {gains} |")
    print(f"\nAt the end: {load_average()}")


if __name__ == "__main__":
    main()
