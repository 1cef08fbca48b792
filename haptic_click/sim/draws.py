"""Per-episode random draws for a whole batch at once.

Each episode draws its knob, grasp and sensor parameters from its own
generator (`physics.draw_knob_params`, `tactile.draw_grasp_params`,
`sensor.draw_sensor_params`, in that order). A generator's `uniform(low,
high)` is `low + (high - low) * u` with `u` its next standard uniform double,
whatever the size asked, so one `random(n)` call per episode followed by the
same arithmetic on columns gives every episode's parameters bit for bit:
`BatchDraws` stands in for the B generators in those functions, the k-th draw
of every episode being column k of the [B, n] matrix. The number of draws of
a knob is fixed (no draw count depends on a drawn value), counted once by
`draw_count`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable, Sequence

import numpy as np


class BatchDraws:
    """B generators' next draws, column by column (the generator methods the parameter draws use).

    Args:
        u: [B, n] standard uniform doubles, row b the next n of episode b's generator.
    """

    def __init__(self, u: np.ndarray):
        self.u, self.k = u, 0

    def _next(self, size: int | None) -> np.ndarray:
        n = 1 if size is None else int(size)
        if self.k + n > self.u.shape[1]:
            raise RuntimeError(f"BatchDraws: {self.k + n} draws asked, {self.u.shape[1]} drawn")
        x = self.u[:, self.k : self.k + n]
        self.k += n
        return x[:, 0] if size is None else x

    def random(self, size: int | None = None) -> np.ndarray:
        """[B] (or [B, size]) standard uniform draws."""
        return self._next(size)

    def uniform(self, low: float = 0.0, high: float = 1.0, size: int | None = None) -> np.ndarray:
        """[B] (or [B, size]) draws on [low, high), as `numpy.random.Generator.uniform` computes them."""
        return low + (high - low) * self._next(size)


def draw_batch(draw: Callable, spec, rngs: Sequence[np.random.Generator | None], u: np.ndarray | None = None):
    """`draw(spec, rng)` for every generator at once: its draws from each, then `draw(spec, BatchDraws)`.

    Args:
        draw: the parameter draws of one episode, given the knob and a generator (or a `BatchDraws`).
        spec: the knob (a `KnobSpec`, hashable).
        rngs: B generators (each advanced by `draw_count(draw, spec)` draws), or None where `u`
            already holds that episode's draws.
        u: [B, draw_count(draw, spec)] the draws of the episodes whose generator is None (the
            other rows are filled here); None: every episode has a generator.

    Returns:
        what `draw` returns (dicts), with [B, ...] arrays: row b what `draw(spec, rngs[b])` gives.
    """
    n = draw_count(draw, spec)
    if u is None:
        u = np.empty((len(rngs), n))
    if u.shape != (len(rngs), n):
        raise ValueError(f"draw_batch: u must be [{len(rngs)}, {n}], got {u.shape}")
    for b, rng in enumerate(rngs):
        if rng is not None:
            rng.random(out=u[b])
    draws = BatchDraws(u)
    out = draw(spec, draws)
    if draws.k != n:
        raise RuntimeError(f"draw_batch: {draws.k} draws used, {n} drawn")
    return _rows(out, len(rngs))


def _rows(out, b: int):
    """`out` (a dict, or a tuple of dicts) with its constants (not drawn) repeated to [B] arrays."""
    if isinstance(out, tuple):
        return tuple(_rows(o, b) for o in out)
    return {k: np.full(b, v, dtype=np.float64) if np.ndim(v) == 0 else v for k, v in out.items()}


@lru_cache(maxsize=None)
def draw_count(draw: Callable, spec) -> int:
    """How many uniform draws `draw(spec, rng)` makes (the same for every episode of the knob)."""
    counter = BatchDraws(np.full((1, 10_000), 0.5))
    draw(spec, counter)
    return counter.k
