"""Seed streams: one user seed, separate streams for data and evaluation.

Episode i of purpose P under seed S uses `SeedSequence([P, S], spawn_key=(i,))`
(the purpose first, so no seed of one stream can alias another's: numpy
splits a large S into several 32-bit words),
so the episodes used for training data (purpose "collect") and those used to
evaluate policies (purpose "evaluate") can never coincide.
"""

from __future__ import annotations

import numpy as np

PURPOSES = {"collect": 0, "evaluate": 1, "controller": 2, "demo": 3, "tune": 4}
"""Stream ids. "tune" holds episodes for development and ablations (`bench/`), so that no choice
is ever made on the "evaluate" episodes that `reproduce` reports."""


def episode_seeds(seed: int, purpose: str, start: int, stop: int) -> list[np.random.SeedSequence]:
    """Seeds of episodes `start..stop-1` of one stream.

    Args:
        seed: the user's seed (int >= 0).
        purpose: one of `PURPOSES`.
        start: first episode index.
        stop: one past the last.
    """
    if purpose not in PURPOSES:
        raise ValueError(f"unknown seed purpose {purpose!r}; one of {sorted(PURPOSES)}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return [np.random.SeedSequence([PURPOSES[purpose], int(seed)], spawn_key=(i,)) for i in range(start, stop)]
