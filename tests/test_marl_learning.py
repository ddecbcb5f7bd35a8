"""Plain QMIX and IQL learn spread-3 clearly beyond a random policy: fast at the fast settings, slow at the defaults."""

from __future__ import annotations

import pytest
import torch as th

from marl import IQL, QMIX, evaluate

# A uniformly random joint policy scores about -79 over the 25 steps of spread-3 (docs/paper-choices.md).
RANDOM_RETURN = -79.0


def test_qmix_learns_spread_beyond_random_in_25k_steps_at_the_fast_settings():
    """The fastest configuration of docs/performance.md (32 vector envs, 8 gradient steps, 3-step returns)."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        fast = dict(n_envs=32, env_backend="vector", gradient_steps=8, n_step=3, learning_rate=1e-3)
        model = QMIX("spread-3", seed=0, epsilon_anneal_time=25_000, **fast).learn(25_000)
        returns, _ = evaluate(model, n_episodes=32, seed=12345)
    finally:
        th.set_num_threads(threads)
    assert returns.mean() > RANDOM_RETURN + 9.0, f"greedy return {returns.mean():.1f}"  # -57.8 when written


@pytest.mark.slow
@pytest.mark.parametrize("algo", [QMIX, IQL])
def test_learns_spread_beyond_random_within_50k_steps(algo):
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        model = algo("spread-3", seed=0).learn(50_000)
        returns, _ = evaluate(model, n_episodes=32, seed=12345)
    finally:
        th.set_num_threads(threads)
    assert returns.mean() > RANDOM_RETURN + 9.0, f"{algo.__name__} greedy return {returns.mean():.1f}"
