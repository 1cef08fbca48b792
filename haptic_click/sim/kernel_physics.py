"""The compiled control step, first half (numba): the phase, the 1 kHz substeps, the contact at the sample instant.

`step_physics` repeats the numpy reference (`KnobDynamics.advance_numpy`, the
contact state of `Tactile.forces`, the sample clock of `BatchSim._read`)
operation for operation; `advance` is the substeps alone (`KnobDynamics.advance`).
See `kernel.py` for the whole step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .columns import (
    DONE,
    LAST_SAMPLE,
    PHASE,
    PHASE_T0,
    SPEED,
    STEP_INDEX,
    W_OMG,
    W_RING,
    W_DECAY,
    W_SLIPPED,
    W_SQRT_DT,
    W_TH0,
    W_THG,
    W_THMAX,
    W_WALL,
)

SUBSTEP_TILE = 8
"""Episodes advanced together through a control period's substeps (`_substeps`)."""


@njit(cache=True)
def _rint(x):
    """numpy's `rint` (round half to even) of a float, with `math.floor` (fewer functions to compile)."""
    f = math.floor(x)
    d = x - f
    if d > 0.5 or (d == 0.5 and f % 2 != 0):
        f += 1
    return float(f)


@njit(cache=True)
def _substeps(P, tab0, table, K, state, slipping, rows, cmd, n_sub, idx, keep, hist, wall_max, th_max, slipped):
    """The substeps of one control period for episodes `rows` (their rows of `state`, `slipping` updated).

    The body is written out here, once, rather than called per substep (a call per substep is
    several times slower). Args as `advance`, plus: K [5] grid start, grid step, largest grid
    index, physics dt, wrist gain; rows [M] int64 the episodes stepped; idx [B] the substep
    whose th_g, ring, om_g go to keep [B, 3]; hist [B, 4, S or 0] th, thg, ring, omg of every
    substep (not kept when its last axis is empty).
    """
    grid0, grid_step, x_max, dt, omg_gain = K[0], K[1], K[2], K[3], K[4]
    m = rows.shape[0]
    w, record = table.shape[1], hist.shape[2] > 0
    # substeps outside, episodes inside: the episodes' independent chains overlap in the CPU.
    # Episodes go in tiles of SUBSTEP_TILE, each tile's state and parameters copied to one small
    # contiguous block for all substeps (rows: the 8 state columns, the 12 parameters, then
    # slipping, the largest wall torque, the largest angle, slipped as 0.0 / 1.0, then kin / k_s): 6-12 % faster
    # than reading the episodes' rows of `state` and `P` at every substep, with the same values.
    tile = np.empty((25, SUBSTEP_TILE))
    rb, t0 = np.empty(SUBSTEP_TILE, np.int64), np.empty(SUBSTEP_TILE, np.int64)
    cm = np.empty(SUBSTEP_TILE)
    for first in range(0, m, SUBSTEP_TILE):
        n = min(SUBSTEP_TILE, m - first)
        for jj in range(n):
            b = rows[first + jj]
            rb[jj], t0[jj], cm[jj] = b, tab0[b], cmd[b]
            for c in range(8):
                tile[c, jj] = state[b, c]
            for c in range(12):
                tile[8 + c, jj] = P[b, c]
            tile[20, jj] = 1.0 if slipping[b] else 0.0
            tile[21, jj], tile[22, jj], tile[23, jj] = 0.0, state[b, 0], 0.0
            tile[24, jj] = P[b, 1] / P[b, 0]  # kin / k_s: the sliding twist (a sign times it is exact)
        for k in range(n_sub):
            for jj in range(n):
                th, om, thg, omg = tile[0, jj], tile[1, jj], tile[2, jj], tile[3, jj]
                delta, ring, ring_v = tile[4, jj], tile[5, jj], tile[6, jj]
                k_s, kin = tile[8, jj], tile[9, jj]
                omg += (cm[jj] - omg) * omg_gain
                thg += omg * dt
                twist = thg - th - delta
                tc = k_s * twist
                over = abs(tc) > (kin if tile[20, jj] > 0.5 else tile[10, jj])
                # the pads slide: they carry the kinetic limit (both sides computed, then selected:
                # faster than a branch here)
                side = 1.0 if twist > 0.0 else (-1.0 if twist < 0.0 else 0.0)
                tc_slide = side * kin
                delta_slide = thg - th - side * tile[24, jj]  # = tc_slide / k_s to the last bit
                tc, delta = (tc_slide, delta_slide) if over else (tc, delta)
                tile[20, jj] = 1.0 if over else 0.0
                tile[23, jj] = 1.0 if over else tile[23, jj]
                pen = max(th - tile[11, jj], 0.0) + min(th - tile[12, jj], 0.0)
                tw = tile[13, jj] * pen + tile[14, jj] * om if pen != 0.0 else 0.0
                fr = tile[15, jj] * om / math.sqrt(om * om + 4e-4)
                x = min(max((th - grid0) / grid_step, 0.0), x_max)
                i = int(x)
                f = x - i
                b = rb[jj]
                j = i - t0[jj]  # the table's window (zero outside)
                d0 = table[b, j] if j >= 0 and j < w else 0.0
                d1 = table[b, j + 1] if j + 1 >= 0 and j + 1 < w else 0.0
                det = d0 + f * (d1 - d0)
                acc = (tc - det - tw - fr - tile[16, jj] * om) * tile[17, jj]
                om = om + acc * dt
                th = th + om * dt
                ring_v += (tile[18, jj] * (tc - ring) - tile[19, jj] * ring_v) * dt
                ring += ring_v * dt
                tile[0, jj], tile[1, jj], tile[2, jj], tile[3, jj] = th, om, thg, omg
                tile[4, jj], tile[5, jj], tile[6, jj], tile[7, jj] = delta, ring, ring_v, tc
                tile[21, jj] = max(tile[21, jj], abs(tw))
                tile[22, jj] = max(tile[22, jj], th)
                if k == idx[b]:
                    keep[b, 0], keep[b, 1], keep[b, 2] = thg, ring, omg
                if record:
                    hist[b, 0, k], hist[b, 1, k], hist[b, 2, k], hist[b, 3, k] = th, thg, ring, omg
        for jj in range(n):
            b = rb[jj]
            for c in range(8):
                state[b, c] = tile[c, jj]
            slipping[b] = tile[20, jj] > 0.5
            wall_max[b], th_max[b], slipped[b] = tile[21, jj], tile[22, jj], tile[23, jj] > 0.5


@njit(cache=True)
def advance(P, tab0, table, K, state, slipping, cmd, hist, wall_max, th_max, slipped):
    """Run the substeps of one control period for every episode (in place).

    Args:
        P: [B, 12] parameters, columns `SUBSTEP_KEYS`.
        tab0, table: [B] first grid index and [B, W] values of the tabulated detent torque (zero outside).
        K: [5] first grid angle (rad), grid spacing (rad), largest grid index used, physics step (s),
            physics step over the wrist loop's time constant.
        state: [B, 8] mechanical state, columns `STATE_KEYS` (updated).
        slipping: [B] bool, the pads were sliding at the last substep (updated).
        cmd: [B] commanded wrist speed (rad/s).
        hist: [B, 4, S] out: th, thg, ring, omg after every substep (S substeps).
        wall_max, th_max: [B] out: largest |wall torque| and knob angle of the period.
        slipped: [B] bool out: the pads slid at some substep.
    """
    n = P.shape[0]
    rows, none = np.arange(n), np.full(n, -1)
    _substeps(
        P,
        tab0,
        table,
        K,
        state,
        slipping,
        rows,
        cmd,
        hist.shape[2],
        none,
        np.empty((n, 3)),
        hist,
        wall_max,
        th_max,
        slipped,
    )


@njit(cache=True)
def _contact_row(G, b, radius_m, thg, ring, turning, time_s, zedge, targ, at, contact):
    """Episode b's contact state (into `contact`) and the blur arguments that move with it (into
    `targ[at:at + 2 * U]`, finger by finger; `step_physics`): the contact of `Tactile.forces`."""
    direction, offset, oa = G[b, 0], G[b, 2], G[b, 3]
    turn = direction * thg
    ey = offset * (math.cos(oa - turn) - math.cos(oa))
    ez = offset * (math.sin(oa - turn) - math.sin(oa))
    normal = G[b, 1] + G[b, 4] * ey
    normal = normal + turning * G[b, 5] * math.sin(2 * np.pi * G[b, 6] * time_s + G[b, 7])
    normal = max(normal, 0.2)
    per_finger = 0.5 * direction * ring
    roll = G[b, 8] * per_finger / (2 * radius_m) * 0.5
    s = G[b, 14]
    n_edges = zedge.shape[0]
    for f in range(2):
        z_c = G[b, 9 + f] + (1.0 - 2.0 * f) * ez + roll
        contact[b, f, 0], contact[b, f, 1], contact[b, f, 2] = normal, per_finger, z_c
        o = at + f * (n_edges + 2)
        for u in range(n_edges):
            x = (zedge[u] - z_c) / s
            targ[o + u] = 0.7978845608 * (x + 0.044715 * (x * x * x))
        x = (z_c - 6.0) / 2.0
        targ[o + n_edges] = 0.7978845608 * (x + 0.044715 * (x * x * x))
        x = (-z_c - 6.0) / 2.0
        targ[o + n_edges + 1] = 0.7978845608 * (x + 0.044715 * (x * x * x))


@njit(cache=True)
def step_physics(a, flags, ints, F, P, tab0, table, state, slipping, G, Q, K, W, targ, contact):
    """First half of one control step of the running episodes: phase, substeps, contact, sample clock.

    Repeats `BatchSim.step` of the numpy reference up to the cover blur's tanh
    (evaluated next by numpy, on `targ`). Finished episodes are left as they are.

    Args:
        a: [B] int64 actions; nothing is changed if one is not 0, 1 or 2.
        flags, ints, F: [B, .] bool / int64 / float64 episode tables, columns `FLAG_KEYS`,
            `INT_KEYS`, `TIME_KEYS` (updated).
        P, tab0, table, state, slipping: as `advance` (state, slipping updated).
        G: [B, 16] grasp matrix; Q: [B, 5] sensor amplitudes (`SENSOR_SCALARS`).
        K: [9 + U] grid start, grid step, largest grid index, physics dt, wrist gain, contact
            radius, control period, sensor rate, substeps per control period, then the U
            distinct column edges along the pad (mm; `compiled_step.pad_edges`).
        W: [B, 9] out: the period's summary (columns `W_*`) for `step_sense`, with the creep
            decay 1 - exp(-dt / tau) (the C library's exp, numpy's on this path too).
        targ: [>= 2 (U + 2) M] out: the tanh arguments of the M running episodes, in their order,
            per finger the U edges and the 2 sides.
        contact: [B, 2, 3] out: normal force, torque carried, contact line z_c per finger.

    Returns:
        M, the number of running episodes, or -1 - b for the first invalid action a[b].
    """
    n = a.shape[0]
    for b in range(n):
        if a[b] < 0 or a[b] > 2:
            return -1 - b
    grid0, grid_step, x_max, dt, omg_gain, radius_m, control_dt, sensor_hz = K[:8]
    n_sub, zedge = int(K[8]), K[9:]
    ibuf, fbuf = np.empty((2, n), dtype=np.int64), np.empty((4, n))
    rows, idx = ibuf[0], ibuf[1]
    cmd, wall_max, th_max, slipped = fbuf[0], fbuf[1], fbuf[2], fbuf[3]
    m = 0
    for b in range(n):
        if flags[b, DONE]:
            continue
        rows[m] = b
        m += 1
        if a[b] > ints[b, PHASE]:
            ints[b, PHASE] = a[b]
        start = ints[b, STEP_INDEX] * control_dt
        t0 = F[b, PHASE_T0]
        sample = t0 + math.floor((start + control_dt - t0) * sensor_hz) / sensor_hz
        idx[b] = min(max(int(_rint((sample - start) / dt)) - 1, 0), n_sub - 1)
        W[b, W_TH0], th_max[b], wall_max[b] = state[b, 0], state[b, 0], 0.0
        cmd[b] = F[b, SPEED] if ints[b, PHASE] == 1 else 0.0
    _substeps(
        P,
        tab0,
        table,
        K,
        state,
        slipping,
        rows[:m],
        cmd,
        n_sub,
        idx,
        W[:, W_THG : W_OMG + 1],
        np.empty((0, 4, 0)),
        wall_max,
        th_max,
        slipped,
    )
    width = 2 * (zedge.shape[0] + 2)
    for j in range(m):
        b = rows[j]
        si = ints[b, STEP_INDEX]
        time_s = si * control_dt + (idx[b] + 1) * dt
        turning = W[b, W_OMG] / F[b, SPEED]
        _contact_row(G, b, radius_m, W[b, W_THG], W[b, W_RING], turning, time_s, zedge, targ, j * width, contact)
        t0 = F[b, PHASE_T0]
        sample = t0 + math.floor(((si + 1) * control_dt - t0) * sensor_hz) / sensor_hz
        dts = max(sample - F[b, LAST_SAMPLE], 0.0)
        F[b, LAST_SAMPLE] = sample
        ints[b, STEP_INDEX] = si + 1
        W[b, W_DECAY] = 1.0 - math.exp(-dts / Q[b, 4])
        W[b, W_SQRT_DT], W[b, W_WALL] = math.sqrt(dts), wall_max[b]
        W[b, W_THMAX], W[b, W_SLIPPED] = th_max[b], slipped[b]  # slipped: 1.0 or 0.0
    return m
