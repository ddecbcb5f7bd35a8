"""The machine's load, printed beside every benchmark's numbers (the machines are shared)."""

from __future__ import annotations

import os


def load_average() -> str:
    """:return: The 1, 5 and 15 minute load averages and the CPU count, as ``uptime`` prints them."""
    try:
        loads = ", ".join(f"{load:.2f}" for load in os.getloadavg())
    except OSError:  # not on every platform
        loads = "n/a"
    return f"load average {loads} on {os.cpu_count()} CPUs"
