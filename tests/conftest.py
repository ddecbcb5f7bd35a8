"""Test-wide settings."""

import pytest
import torch

# Small networks: one thread is faster than two fighting over a shared 2-core machine.
torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _one_thread_seeded_torch():
    """Every test starts on one torch thread with torch's global generator seeded (some tests change either)."""
    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
