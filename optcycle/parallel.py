"""Run independent tasks in parallel on ``dask.distributed``: a local cluster of single-threaded worker
processes, or an existing scheduler, with unchanged code.

This is the one executor of optcycle: the range map's continuation chains run on it, and the Monte-Carlo's
runs (``montecarlo.run_plain``, through ``api.monte_carlo_mapper``). Its contract:

- ``fn`` is a top-level function (workers import it by name) taking one task of plain data (dicts,
  lists, numbers, strings: a validated problem travels as its JSON dict, never as CasADi objects) and
  returning plain data;
- tasks are submitted with unique keys (``pure=False``): running the same task twice runs it twice;
- every worker process runs one task at a time (IPOPT with MUMPS is not thread-safe: local workers have
  one thread, and tasks on an external worker with more threads take a per-process lock);
- a worker keeps what is expensive to build (a Designer: an NLP and its derivatives, about 2 s) in a
  process cache, :func:`cached`, keyed by the caller (e.g. by the problem's structure);
- results come back in task order, whatever the order of completion, so a parallel run returns what the
  serial one returns;
- ``workers=0`` runs the tasks here, one after the other, without Dask (debugging; the same cache).

Progress: a task may call :func:`emit` with a small dict; the caller's ``on_event`` receives it (through
the scheduler's event log from a worker), and ``on_done(index, result)`` is called as each task finishes
(``as_completed``).
"""

from __future__ import annotations

import logging
import threading
import uuid
from collections import OrderedDict
from typing import Any, Callable, Sequence

from .problem import ProblemError

SCHEDULER_TIMEOUT_S = 3.0
"""How long to wait for an external scheduler to answer before saying it is unreachable, s."""
WORKER_WAIT_S = 10.0
"""How long to wait for an external scheduler to have at least one worker, s."""
CACHE_SIZE = 4
"""Expensive objects a worker process keeps (least recently used dropped first)."""


class ExecutorError(ProblemError):
    """The executor cannot run (no scheduler at the address, no workers, bad worker count); one line."""


class TaskError(RuntimeError):
    """A task raised; the message names the task and the remote error."""


# --- inside a worker (or this process) ---------------------------------------------------------------

_cache: "OrderedDict[str, Any]" = OrderedDict()
_cache_lock = threading.Lock()
_task_lock = threading.Lock()              # one task at a time per process (IPOPT/MUMPS)
_local = threading.local()                 # the running task's event sink (topic or local callback)


def cached(key: str, build: Callable[[], Any]) -> Any:
    """The process-wide object for ``key``, built by ``build()`` on first use and kept (LRU, a few)."""
    with _cache_lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    obj = build()
    with _cache_lock:
        _cache[key] = obj
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return obj


def clear_cache() -> None:
    with _cache_lock:
        _cache.clear()


def emit(event: dict[str, Any]) -> None:
    """Report progress from inside a task (plain data); a no-op when nobody listens."""
    sink = getattr(_local, "sink", None)
    if sink is None:
        return
    if callable(sink):
        sink(event)
        return
    try:
        from distributed import get_worker
        get_worker().log_event(sink, event)
    except (ImportError, ValueError):      # not inside a worker after all
        pass


def _call(fn: Callable[[Any], Any], task: Any, sink: Any) -> Any:
    """What a worker runs: ``fn(task)``, one at a time in this process, with the event sink set."""
    with _task_lock:
        _local.sink = sink
        try:
            return fn(task)
        finally:
            _local.sink = None


# --- the caller's side ---------------------------------------------------------------------------------

def run(fn: Callable[[Any], Any], tasks: Sequence[Any], *, workers: int = 1, scheduler: str | None = None,
        name: str = "optcycle", on_done: Callable[[int, Any], None] | None = None,
        on_event: Callable[[dict[str, Any]], None] | None = None) -> list[Any]:
    """``[fn(t) for t in tasks]``, in parallel on Dask (``workers`` local single-threaded processes, or the
    scheduler at ``scheduler``), or here (``workers=0``, no scheduler). Results in task order.

    Raises :class:`ExecutorError` (one line) when the scheduler does not answer within
    :data:`SCHEDULER_TIMEOUT_S` or has no workers, :class:`TaskError` when a task raises."""
    tasks = list(tasks)
    if scheduler is None and workers == 0:
        return _run_here(fn, tasks, on_done, on_event)
    if scheduler is None and workers < 1:
        raise ExecutorError(f"--workers = {workers}: must be a whole number >= 1 (or 0: in this process, no Dask)")
    with _client(workers, scheduler) as client:
        topic = f"{name}-events-{uuid.uuid4().hex}"
        if on_event is not None:
            client.subscribe_topic(topic, lambda ev: on_event(ev[1]))
        return _run_dask(client, fn, tasks, name, topic if on_event is not None else None, on_done)


def _run_here(fn, tasks, on_done, on_event) -> list[Any]:
    out = []
    for i, task in enumerate(tasks):
        out.append(_call(fn, task, on_event))
        if on_done is not None:
            on_done(i, out[-1])
    return out


def _run_dask(client, fn, tasks, name, topic, on_done) -> list[Any]:
    from distributed import as_completed

    run_id = uuid.uuid4().hex[:12]
    futures = [client.submit(_call, fn, task, topic, key=f"{name}-{i}-{run_id}", pure=False)
               for i, task in enumerate(tasks)]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list[Any] = [None] * len(futures)
    try:
        for fut in as_completed(futures):
            i = index[fut.key]
            if fut.status == "error":
                exc = fut.exception()
                raise TaskError(f"task {i} ({name}) failed on a worker: {type(exc).__name__}: {exc}") from exc
            results[i] = fut.result()
            if on_done is not None:
                on_done(i, results[i])
    finally:
        for f in futures:
            f.release()
    return results


_open: "set[_client]" = set()
"""The clients (and local clusters) open now: :func:`shutdown` closes them from another thread."""
_open_lock = threading.Lock()


def shutdown() -> None:
    """Close every open client and local cluster now (the user interrupted: the run's thread is still waiting
    on them). The worker processes stop and their semaphores are released, instead of being left to the
    interpreter's exit (``resource_tracker: ... leaked semaphore objects``). Best effort, never raises."""
    with _open_lock:
        clients = list(_open)
    for c in clients:
        try:
            c.close()
        except Exception:  # noqa: BLE001 - leaving anyway
            pass


class _client:
    """A Dask client on a fresh local cluster (closed afterwards) or on an existing scheduler."""

    def __init__(self, workers: int, scheduler: str | None) -> None:
        self.workers, self.scheduler = workers, scheduler
        self.cluster = self.client = None
        self._closing = threading.Lock()
        self._shut = False

    def __enter__(self):
        with _open_lock:
            _open.add(self)
        try:
            return self._connect()
        except BaseException:
            self.close()
            raise

    def _connect(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError:            # pragma: no cover - a dependency
            raise ExecutorError("parallel runs need dask.distributed: pip install 'dask[distributed]' "
                                "(or --workers 0 to run in this process)") from None
        quiet = logging.ERROR
        if self.scheduler is None:
            # the local workers' own logs at CRITICAL: an interrupt goes to the whole process group, and a worker
            # whose scheduler closed first logs its failed heartbeat with a traceback (seen under load, 2026-12-18);
            # a task's own error reaches the client as the task's exception
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.CRITICAL, scheduler_port=0)
            if self._shut:                     # shut down (interrupted) while the cluster was starting
                self.close()
                raise ExecutorError("the local Dask cluster was shut down while it started")
            self.client = Client(self.cluster)
            return self.client
        logging.getLogger("distributed").setLevel(quiet)
        try:
            self.client = Client(self.scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise ExecutorError(f"--scheduler {self.scheduler}: no Dask scheduler answers there within "
                                f"{SCHEDULER_TIMEOUT_S:g} s ({_first_line(exc)})") from None
        except (ValueError, TypeError) as exc:
            raise ExecutorError(f"--scheduler {self.scheduler!r}: not a scheduler address "
                                f"({_first_line(exc)}); expected e.g. tcp://HOST:8786") from None
        try:
            self.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            self.close()
            raise ExecutorError(f"--scheduler {self.scheduler}: the scheduler has no workers (waited "
                                f"{WORKER_WAIT_S:g} s); start some with `dask worker {self.scheduler} --nthreads 1`") \
                from None
        return self.client

    def close(self) -> None:
        """Close the client, then the local cluster (its worker processes); once, from whichever thread."""
        with self._closing:
            self._shut = True
            with _open_lock:
                _open.discard(self)
            client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
            log = logging.getLogger("distributed")
            level = log.level
            log.setLevel(logging.CRITICAL)     # a nanny cancelled while it closes (an interrupt) logs a traceback
            try:
                if client is not None:
                    client.close()
                if cluster is not None:
                    cluster.close()
            finally:
                log.setLevel(level)

    def __exit__(self, *exc) -> None:
        self.close()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


__all__ = ["ExecutorError", "SCHEDULER_TIMEOUT_S", "TaskError", "cached", "clear_cache", "emit", "run", "shutdown"]
