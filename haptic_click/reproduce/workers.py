"""`reproduce`'s tasks in spawned worker processes (`run_graph`), stopped cleanly by Ctrl-C and SIGTERM."""

from __future__ import annotations

import multiprocessing
import queue
import signal
import time
from collections.abc import Callable, Hashable
from typing import Any


def _worker_init() -> None:
    """Pool workers: Ctrl-C is the parent's to handle; SIGTERM (from `Pool.terminate`)
    exits through ``finally`` blocks, so a worker never leaves a temp file."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_143)


def _exit_143(signum, frame) -> None:
    raise SystemExit(143)


def critical_paths(tasks: dict) -> dict:
    """Each task's cost plus the costliest chain of tasks that wait for it (its priority in `run_graph`).

    Args:
        tasks: key -> a task with ``deps`` (keys of tasks it reads) and ``cost``.

    Raises:
        ValueError: a dependency that is not a task, or a cycle.
    """
    waiting: dict[Hashable, list] = {k: [] for k in tasks}
    for k, t in tasks.items():
        for d in t.deps:
            if d not in tasks:
                raise ValueError(f"task {k!r} reads {d!r}, which is not a task")
            waiting[d].append(k)
    path: dict[Hashable, float] = {}
    visiting: set = set()

    def chain(k) -> float:
        if k not in path:
            if k in visiting:
                raise ValueError(f"the tasks have a cycle through {k!r}")
            visiting.add(k)
            path[k] = tasks[k].cost + max((chain(w) for w in waiting[k]), default=0.0)
        return path[k]

    for k in tasks:
        chain(k)
    return path


def timed_call(fn: Callable[[Any, dict], Any], args: Any, inputs: dict) -> tuple[Any, float]:
    """``fn(args, inputs)`` and the CPU seconds it took in this process (`time.process_time`)."""
    start = time.process_time()
    result = fn(args, inputs)
    return result, time.process_time() - start


def run_graph(fn: Callable[[Any, dict], Any], tasks: dict, workers: int, cpu: dict | None = None) -> dict:
    """Run every task as ``fn(task.args, {dep: its result})`` once the tasks it reads are done.

    Of the tasks that can start, the one with the costliest chain after it goes first
    (`critical_paths`). With ``workers > 1`` they run in that many spawned processes
    (`fn` must be a module-level function: it is pickled by name; results come back pickled);
    Ctrl-C / SIGTERM stop them all quietly, and a task's error stops the rest and is raised here.
    With one worker they run in this process, in the same order. A `cpu` dict receives each
    task's CPU seconds in the process that ran it (key -> seconds).

    Returns:
        key -> result, for every task.
    """
    prio = critical_paths(tasks)
    pending, done = set(tasks), {}

    def next_ready():
        ready = [k for k in pending if all(d in done for d in tasks[k].deps)]
        return max(ready, key=lambda k: (prio[k], repr(k))) if ready else None

    def inputs(k) -> dict:
        return {d: done[d] for d in tasks[k].deps}

    times = cpu if cpu is not None else {}
    if workers <= 1:
        while pending:
            k = next_ready()
            pending.discard(k)
            done[k], times[k] = timed_call(fn, tasks[k].args, inputs(k))
        return done
    ctx = multiprocessing.get_context("spawn")
    sigint = signal.signal(signal.SIGINT, signal.SIG_IGN)  # workers are born ignoring Ctrl-C
    try:
        pool = ctx.Pool(processes=workers, initializer=_worker_init)
    finally:
        signal.signal(signal.SIGINT, sigint)
    finished: queue.SimpleQueue = queue.SimpleQueue()
    running = 0
    try:
        while pending or running:
            while running < workers and (k := next_ready()) is not None:
                pending.discard(k)
                running += 1
                pool.apply_async(
                    timed_call,
                    (fn, tasks[k].args, inputs(k)),
                    callback=lambda r, k=k: finished.put((k, True, r)),
                    error_callback=lambda e, k=k: finished.put((k, False, e)),
                )
            if not running:
                raise RuntimeError("no task can start")  # unreachable after critical_paths' checks
            while True:
                try:
                    k, ok, result = finished.get(timeout=0.5)  # a timeout keeps Ctrl-C responsive
                    break
                except queue.Empty:
                    continue
            running -= 1
            if not ok:
                raise result
            done[k], times[k] = result
        pool.close()
        return done
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
