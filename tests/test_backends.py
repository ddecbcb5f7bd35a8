"""Tests of ``marl.bench.backends.run_tasks`` on the local process pool (Ray: ``tests/test_bench.py``)."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import pytest

from marl.bench.backends import RAY_MISSING, run_tasks
from marl.cli import main


def _square(x: int) -> int:
    return x * x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x


def _sleep_until_interrupted(seconds: float) -> str:
    try:
        time.sleep(seconds)
    except KeyboardInterrupt:
        return "interrupted"
    return "slept"


def test_every_item_is_yielded_with_its_result():
    assert sorted(run_tasks(_square, range(5), jobs=2)) == [(x, x * x) for x in range(5)]


def _announce(x: int) -> int:
    print(f"start {x}", flush=True)
    return x


def test_a_call_starts_only_once_the_one_before_was_handled(capfd):
    for item, _ in run_tasks(_announce, range(3), jobs=1):
        print(f"done {item}", flush=True)
    assert capfd.readouterr().out.split("\n")[:6] == ["start 0", "done 0", "start 1", "done 1", "start 2", "done 2"]


def test_an_exception_of_a_call_is_raised_from_the_iterator():
    with pytest.raises(ValueError, match="three"):
        list(run_tasks(_fail_on_three, [1, 2, 3, 4], jobs=2))


def test_sigterm_interrupts_the_running_calls_once_and_starts_no_more():
    threading.Timer(2.0, os.kill, (os.getpid(), signal.SIGTERM)).start()
    results = []
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        for item, result in run_tasks(_sleep_until_interrupted, [60.0] * 5, jobs=2):
            results.append((item, result))
    # The two running calls saw a KeyboardInterrupt and returned; the three others never started.
    assert results == [(60.0, "interrupted")] * 2 and time.monotonic() - start < 30


def test_a_missing_ray_names_the_extra_that_installs_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ImportError, match=r"pip install sb3-ctx\[ray\]"):
        run_tasks(_square, [1], backend="ray")
    args = ["bench", "--profile", "smoke", "--results", str(tmp_path), "--only", "iql/", "--backend", "ray"]
    assert main(args) == 1
    assert RAY_MISSING in capsys.readouterr().err


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="unknown backend 'slurm'"):
        run_tasks(_square, [1], backend="slurm")
    with pytest.raises(ValueError, match="jobs must be >= 1"):
        run_tasks(_square, [1], jobs=0)
    with pytest.raises(ValueError, match="a Ray address needs the ray backend"):
        run_tasks(_square, [1], ray_address="auto")
