"""The knob x seed jobs of `reproduce` in spawned worker processes, stopped cleanly by Ctrl-C and SIGTERM."""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable
from typing import Any


def _worker_init() -> None:
    """Pool workers: Ctrl-C is the parent's to handle; SIGTERM (from `Pool.terminate`)
    exits through ``finally`` blocks, so a worker never leaves a temp file."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_143)


def _exit_143(signum, frame) -> None:
    raise SystemExit(143)


def run_parallel(fn: Callable[[Any], Any], jobs: list, workers: int) -> list:
    """`fn` (a module-level function: it is pickled by name) over `jobs` in spawned worker processes;
    Ctrl-C / SIGTERM stop them all quietly."""
    ctx = multiprocessing.get_context("spawn")
    sigint = signal.signal(signal.SIGINT, signal.SIG_IGN)  # workers are born ignoring Ctrl-C
    try:
        pool = ctx.Pool(processes=workers, initializer=_worker_init)
    finally:
        signal.signal(signal.SIGINT, sigint)
    try:
        done = pool.map(fn, jobs, chunksize=1)
        pool.close()
        return done
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
