"""The detent torque on the travel grid: each episode's table, kept as the window where it is not zero.

`KnobDynamics` interpolates the tabulated torque of its episodes' mechanisms
(`knobs.switch_torque`, `knobs.wells_torque`) at every substep; both kernels
read the same windows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernel_physics import _rint
from .knobs import DEG, KnobSpec

GRID_DEG = 0.05  # resolution of the tabulated detent profile
GRID_LO_DEG = -20.0
GRID_HI_DEG = 260.0
_GRID = np.arange(GRID_LO_DEG, GRID_HI_DEG + GRID_DEG, GRID_DEG) * DEG


def detent_support(spec: KnobSpec, p: dict[str, float]) -> tuple[float, float]:
    """Travel angles (rad) outside which the episode's detent torque is exactly zero.

    A switch is flat outside its click (`start` to `end`, or the end of the
    snap if that came later); a row of wells before the first well and past
    the last well's forward capture (see `switch_torque`, `wells_torque`).
    """
    if spec.mechanism == "switch":
        start, width = p["click_start"], p["click_width"]
        return start, np.maximum(start + width, start + p["peak_fraction"] * width + p["snap"])
    return p["free_travel"], p["free_travel"] + (spec.n_wells - 1) * p["spacing"] + p["capture"]


def detent_table(spec: KnobSpec, p: dict[str, float]) -> np.ndarray:
    """Tabulate one episode's detent torque on the travel grid (`GRID_DEG` steps)."""
    return detent_tables(spec, [p])[0]


def stack_params(params: list[dict[str, float]] | dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """B episodes' parameters as [B] arrays per key, from a list of B dicts (or already stacked)."""
    if isinstance(params, dict):
        return params
    return {k: np.array([q[k] for q in params]) for k in params[0]}


def detent_tables(spec: KnobSpec, params: list[dict[str, float]] | dict[str, np.ndarray]) -> np.ndarray:
    """[B, G] the detent tables of B episodes (`detent_table` of each; params as `stack_params` takes them).

    The torque function is evaluated once for all episodes, each on a window
    of grid points that covers its `detent_support` (plus two points either
    side, `detent_windows`); the rest of each table is the zero the function
    gives there. Every entry is the function's value at that grid point, so the
    tables are the full per-episode evaluation's (bit for bit for the wells; for the
    switches to an ulp or two where numpy's vectorised power rounds otherwise than the
    compiled kernel's), several times faster.
    """
    start, values = detent_windows(spec, params)
    table = np.zeros((len(start), len(_GRID)))
    np.put_along_axis(table, start[:, None] + np.arange(values.shape[1]), values, axis=1)
    return table


def detent_windows(
    spec: KnobSpec, params: list[dict[str, float]] | dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """The detent tables as windows: the grid index where each starts [B] and the values on it [B, W].

    Outside its window an episode's table is zero (`detent_tables`), and so is
    the value `window_value` gives there; W is the widest window of the batch.
    """
    p = stack_params(params)
    lo, hi = detent_support(spec, p)
    first = np.maximum(np.searchsorted(_GRID, lo) - 2, 0)
    width = int((np.minimum(np.searchsorted(_GRID, hi) + 2, len(_GRID)) - first).max())
    first = np.minimum(first, len(_GRID) - width).astype(np.int64)  # window b: grid[first[b]:first[b] + width]
    values = np.empty((len(first), width))
    if spec.mechanism == "switch":
        keys = ("click_start", "click_width", "peak_fraction", "detent_peak", "snap")
        switch_windows(_GRID, first, *(np.asarray(p[k], dtype=np.float64) for k in keys), values)
    else:
        keys = ("free_travel", "spacing", "capture", "detent_peak", "snap")
        wells_windows(_GRID, first, *(np.asarray(p[k], dtype=np.float64) for k in keys), float(spec.n_wells), values)
    return first, values


@njit(cache=True, error_model="numpy")
def switch_windows(grid, first, start, width, frac, peak, snap, out):
    """`knobs.switch_torque(u, start, width, frac, peak, snap)` in one compiled pass, u[b, j] = grid[first[b] + j].

    The operations of the numpy function in its order, element by element, each
    element computing only the branch it takes: the same values to the last bit
    (`tests/test_sim_physics.py`), several times faster.

    Args:
        grid: [G] travel angles (rad); first: [B] int64 where each episode's window starts in it.
        start, width, frac, peak, snap: [B] per episode.
        out: [B, W] the torque (N·m) at grid[first[b]:first[b] + W].
    """
    for b in range(out.shape[0]):
        st, pk, sn = start[b], peak[b], snap[b]
        fw, u_peak, end = frac[b] * width[b], st + frac[b] * width[b], st + width[b]
        drop_scale, back_scale, back_span, snap_end = 1.5 * pk, -0.5 * pk, end - u_peak - sn, u_peak + sn
        for j in range(out.shape[1]):
            x = grid[first[b] + j]
            if x < u_peak:
                out[b, j] = pk * min(max((x - st) / fw, 0.0), 1.0) ** 1.5 if x > st else 0.0
            elif x < snap_end:
                out[b, j] = pk - drop_scale * min(max((x - u_peak) / sn, 0.0), 1.0)
            elif x < end:
                out[b, j] = back_scale * min(max((end - x) / back_span, 0.0), 1.0)
            else:
                out[b, j] = 0.0


@njit(cache=True, error_model="numpy")
def wells_windows(grid, first, free_travel, spacing, capture, peak, snap, n_wells, out):
    """`knobs.wells_torque(u - free_travel, spacing, capture, peak, snap, n_wells)` in one compiled pass,
    u[b, j] = grid[first[b] + j].

    The operations of the numpy function in its order (IEEE division, as numpy's), element by
    element: the same values to the last bit (`tests/test_sim_physics.py`), several times faster.

    Args:
        grid: [G] travel angles (rad); first: [B] int64 where each episode's window starts in it.
        free_travel, spacing, capture, peak, snap: [B] per episode.
        n_wells: the number of wells (as a float).
        out: [B, W] the torque (N·m) at grid[first[b]:first[b] + W].
    """
    for b in range(out.shape[0]):
        sp, cap, pk, sn = spacing[b], capture[b], peak[b], snap[b]
        top, scale = cap - sn, -0.6 * pk
        for j in range(out.shape[1]):
            x = grid[first[b] + j] - free_travel[b]
            k = min(max(_rint(x / sp), 0.0), n_wells - 1.0)
            d = x - k * sp  # offset from the nearest well
            fwd = pk * d / top if d < top else pk * min(max((cap - d) / sn, 0.0), 1.0)
            if d > cap:
                fwd = 0.0
            y = min(max(-d / cap, 0.0), 1.0)
            back = scale * (y / 0.9 if y < 0.9 else (1.0 - y) / 0.1)
            if k == 0.0 and d < 0.0:
                back = 0.0
            out[b, j] = fwd if d >= 0.0 else back


def window_value(start: np.ndarray, values: np.ndarray, rows: np.ndarray, i: np.ndarray) -> np.ndarray:
    """[B] the tabulated detent torque at grid indices i [B] of `detent_windows` (zero outside the windows)."""
    j = i - start
    inside = (j >= 0) & (j < values.shape[1])
    return np.where(inside, values[rows, np.where(inside, j, 0)], 0.0)


def widen(values: np.ndarray, width: int) -> np.ndarray:
    """Detent windows [B, W] padded with zeros to [B, width] (the torque there is zero too)."""
    return values if values.shape[1] >= width else np.pad(values, ((0, 0), (0, width - values.shape[1])))
