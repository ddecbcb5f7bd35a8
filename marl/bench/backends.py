"""
Run independent Python callables, a few at a time, on this machine's cores or on a Ray cluster: what
``marl bench`` runs its grid with, and what a search can run its trials with.

::

    from marl.bench.backends import run_tasks

    for item, result in run_tasks(train_one, configs, backend="ray", jobs=8):
        print(item, result)

Both backends run each call in a worker process of their own (``local``: a
:class:`concurrent.futures.ProcessPoolExecutor`; ``ray``: one Ray task with one CPU), and both stop the same way
on Ctrl-C or SIGTERM: see :func:`run_tasks`.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import multiprocessing
import os
import signal
import threading
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, TypeVar

Item = TypeVar("Item")
Result = TypeVar("Result")

BACKENDS = ("local", "ray")
DEFAULT_MAX_RETRIES = 3
RAY_WAIT_S = 0.5  # how soon a Ctrl-C reaches the Ray driver's loop
RAY_MISSING = "the ray backend needs Ray, which is not installed: pip install sb3-ctx[ray]"


def run_tasks(
    fn: Callable[[Item], Result],
    items: Iterable[Item],
    backend: str = "local",
    jobs: int | None = None,
    ray_address: str | None = None,
    max_retries: int = DEFAULT_MAX_RETRIES,
    retry_exceptions: tuple[type[BaseException], ...] = (),
) -> Iterator[tuple[Item, Result]]:
    """
    Call ``fn(item)`` for every item, at most ``jobs`` at once, each call in a worker process, and yield
    ``(item, result)`` as the calls complete (not in the order of ``items``).

    Stopping: a SIGINT (Ctrl-C) or SIGTERM received by this process while the iterator runs starts no further
    call and raises ``KeyboardInterrupt`` inside each running call, once (a real SIGINT to its worker's main
    thread, so blocking waits are interrupted too). A call that handles it and returns (say, after its
    subprocess saved a checkpoint) is still yielded; then the iterator raises ``KeyboardInterrupt``.

    An exception raised by a call (after the Ray retries) stops the other calls the same way and is raised from
    the iterator; so does closing the iterator early (``break`` out of the loop).

    :param fn: A picklable callable (a module-level function, or a :func:`functools.partial` of one).
    :param items: Its picklable arguments, one call each.
    :param backend: ``"local"``: a process pool on this machine; ``"ray"``: one Ray task per call, with one CPU.
    :param jobs: Calls at once; ``None``: one per CPU (of this machine, or of the Ray cluster).
    :param ray_address: The Ray cluster to connect to (e.g. ``"auto"`` or ``"ray://head:10001"``); ``None``:
        start a local Ray instance with ``jobs`` CPUs (all without), no dashboard. Ray backend only.
    :param max_retries: Ray backend: times a call whose worker process or node died is run again.
    :param retry_exceptions: Ray backend: exceptions of ``fn`` that also make the call run again (within
        ``max_retries``).
    :return: An iterator of ``(item, result)``.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid ones are {list(BACKENDS)}")
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if backend == "local":
        if ray_address is not None:
            raise ValueError("a Ray address needs the ray backend")
        return _run_local(fn, list(items), jobs or os.cpu_count() or 1)
    _import_ray()  # fails here, not at the first result, when Ray is missing
    return _run_ray(fn, list(items), jobs, ray_address, max_retries, retry_exceptions)


def init_ray(address: str | None = None, jobs: int | None = None) -> int:
    """
    Connect this process to Ray, once: to the cluster at ``address``, or a new local instance with ``jobs`` CPUs
    (all of them without) and no dashboard.

    :param address: A cluster address, or ``None``.
    :param jobs: CPUs of a local instance; with an address, a cap on the calls at once.
    :return: The calls that run at once: the cluster's CPUs, at most ``jobs``.
    :raises ImportError: Ray is not installed (naming the extra that installs it).
    """
    ray = _import_ray()
    if not ray.is_initialized():
        ray.init(address=address, num_cpus=None if address else jobs, include_dashboard=False)
    cpus = int(ray.cluster_resources().get("CPU", 1))
    return min(cpus, jobs) if jobs else cpus


# ---- inside a worker -----------------------------------------------------------------------------------------


class _NotStarted:
    """The result of a call that a stop request reached before it started (never yielded)."""


class _RunningCall:
    """The call running in this worker process: a stop request interrupts it once, an idle worker never."""

    running = False
    interrupted = False

    @classmethod
    def interrupt(cls, signum: int, frame: Any) -> None:
        """SIGINT handler: ``KeyboardInterrupt`` in the running call, the first time only."""
        if cls.running and not cls.interrupted:
            cls.interrupted = True
            raise KeyboardInterrupt

    @classmethod
    def call(cls, fn: Callable[[Item], Result], item: Item) -> Result:
        """:return: ``fn(item)``, interruptible by :meth:`interrupt`."""
        cls.running, cls.interrupted = True, False
        # Ray's workers block SIGINT; unblocked, it reaches the call and any process the call starts.
        mask = signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        try:
            return fn(item)
        finally:
            cls.running = False
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _interrupt_this_thread_when(wait: Callable[[], Any]) -> None:
    """Start a thread that, once ``wait()`` returns, sends SIGINT to the calling thread if a call runs."""
    target = threading.get_ident()

    def watch() -> None:
        try:
            wait()
        except Exception:  # the stop flag went away with its driver: nothing to stop
            return
        if _RunningCall.running:
            signal.pthread_kill(target, signal.SIGINT)

    threading.Thread(target=watch, name="stop-watcher", daemon=True).start()


# ---- local: a process pool -----------------------------------------------------------------------------------

_local_stop: Any = None  # this pool worker's stop event


def _start_local_worker(stop: Any) -> None:
    global _local_stop
    _local_stop = stop
    signal.signal(signal.SIGINT, _RunningCall.interrupt)  # also when the driver inherited SIGINT ignored
    _interrupt_this_thread_when(stop.wait)


def _local_call(fn: Callable[[Item], Result], item: Item) -> Result | _NotStarted:
    if _local_stop.is_set():
        return _NotStarted()
    return _RunningCall.call(fn, item)


def _run_local(fn: Callable[[Item], Result], items: list[Item], jobs: int) -> Iterator[tuple[Item, Result]]:
    stop = multiprocessing.get_context().Event()
    with (
        ProcessPoolExecutor(max_workers=jobs, initializer=_start_local_worker, initargs=(stop,)) as pool,
        _stop_on_signals(stop.set),
    ):
        # At most `jobs` calls submitted at a time, the next once a result was yielded: a call starts only when a
        # worker is free for it, after the caller handled the one before (its output comes first).
        waiting = iter(items)
        running = {pool.submit(_local_call, fn, item): item for item in itertools.islice(waiting, jobs)}
        try:
            while running:
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    item, result = running.pop(future), future.result()
                    if not isinstance(result, _NotStarted):
                        yield item, result
                    for following in itertools.islice(waiting, 0 if stop.is_set() else 1):
                        running[pool.submit(_local_call, fn, following)] = following
        except BaseException:
            stop.set()
            raise
    if stop.is_set():
        raise KeyboardInterrupt


# ---- ray -------------------------------------------------------------------------------------------------------


class _StopFlag:
    """A Ray actor every call of one :func:`run_tasks` watches: set, it stops them."""

    def __init__(self) -> None:
        self._event = asyncio.Event()

    async def set(self) -> None:
        self._event.set()

    async def is_set(self) -> bool:
        return self._event.is_set()

    async def wait(self) -> None:
        await self._event.wait()


_ray_watched: set[str] = set()  # the stop flags this Ray worker process watches already


def _ray_call(fn: Callable[[Item], Result], item: Item, stop: Any, stop_id: str) -> Result | _NotStarted:
    import ray

    if ray.get(stop.is_set.remote()):
        return _NotStarted()
    if stop_id not in _ray_watched:
        _ray_watched.add(stop_id)
        _interrupt_this_thread_when(lambda: ray.get(stop.wait.remote()))
    previous = signal.signal(signal.SIGINT, _RunningCall.interrupt)
    try:
        return _RunningCall.call(fn, item)
    finally:
        signal.signal(signal.SIGINT, previous)


def _run_ray(
    fn: Callable[[Item], Result],
    items: list[Item],
    jobs: int | None,
    address: str | None,
    max_retries: int,
    retry_exceptions: tuple[type[BaseException], ...],
) -> Iterator[tuple[Item, Result]]:
    ray = _import_ray()
    at_once = init_ray(address, jobs)
    stop, stop_id = ray.remote(num_cpus=0)(_StopFlag).remote(), uuid.uuid4().hex
    task = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=list(retry_exceptions) or False)
    call = task(_ray_call)
    stopping = threading.Event()

    def request_stop() -> None:
        stopping.set()
        stop.set.remote()

    pending = list(reversed(items))
    in_flight: dict[Any, Item] = {}
    try:
        with _stop_on_signals(request_stop):
            while True:
                while pending and not stopping.is_set() and len(in_flight) < at_once:
                    item = pending.pop()
                    in_flight[call.remote(fn, item, stop, stop_id)] = item
                if not in_flight:
                    break
                # With a timeout: Ray runs no Python signal handler while it waits.
                done, _ = ray.wait(list(in_flight), num_returns=1, timeout=RAY_WAIT_S)
                if done:
                    item = in_flight.pop(done[0])
                    result = ray.get(done[0])
                    if not isinstance(result, _NotStarted):
                        yield item, result
    except BaseException:
        request_stop()  # and let the other calls stop as cleanly as on Ctrl-C
        if in_flight:
            ray.wait(list(in_flight), num_returns=len(in_flight))
        raise
    finally:
        ray.kill(stop)
    if stopping.is_set():
        raise KeyboardInterrupt


# ---- helpers -------------------------------------------------------------------------------------------------


@contextlib.contextmanager
def _stop_on_signals(request_stop: Callable[[], None]) -> Iterator[None]:
    """Within: SIGINT and SIGTERM call ``request_stop`` instead of ending the process."""

    def handler(signum: int, frame: Any) -> None:
        request_stop()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as error:
        raise ImportError(RAY_MISSING) from error
    return ray
