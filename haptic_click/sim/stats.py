"""Small statistics shared by the datasheet and the evaluation."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion.

    Args:
        successes: number of successes.
        n: number of trials (> 0).
        z: normal quantile (default: 95 %).

    Returns:
        (low, high) in [0, 1].
    """
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, {n}], got {successes}")
    p = successes / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def success_summary(success, failure) -> dict:
    """Rate, 95 % Wilson interval, episodes, successes and failure reasons of a set of episodes.

    Args:
        success: [n] bool per episode.
        failure: [n] failure reason per episode ("" or None for a success).

    Returns:
        dict: `rate`, `ci95`, `episodes`, `successes`, `failures` (reason -> count, most common first).
    """
    success = np.asarray(success, dtype=bool)
    k, n = int(success.sum()), len(success)
    return {
        "rate": k / n,
        "ci95": list(wilson_interval(k, n)),
        "episodes": n,
        "successes": k,
        "failures": dict(Counter(str(f) for f in failure if f).most_common()),
    }
