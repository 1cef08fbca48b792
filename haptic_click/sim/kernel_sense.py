"""The compiled control step, second half (numba): cell forces, the sensor chain, the normalisation, the labels.

`step_sense` repeats the rest of the numpy reference's step (`contact_forces`,
`SensorChain.read`, `Normaliser`, the label logic of `BatchSim.step`)
operation for operation. See `kernel.py` for the whole step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernel_physics import _rint
from .pcg64 import standard_normals

from .columns import (
    BREAK,
    CLICKED,
    CLICK_ANGLE,
    CLICK_STEP,
    CODE,
    DONE,
    EP_T,
    EXCESSIVE,
    INSUFFICIENT,
    NEAR_BREAKING,
    PHASE,
    SECOND_CLICK,
    SLIP,
    STOP_COUNT,
    STOP_STEP,
    STUCK,
    SUCCESS,
    TERMINATED,
    TIMEOUT,
    TRUNCATED,
    WALL_PUSH,
    WINDOW_HI,
    WINDOW_LO,
    W_DECAY,
    W_SLIPPED,
    W_SQRT_DT,
    W_TH0,
    W_THMAX,
    W_WALL,
)


@njit(cache=True)
def _forces_row(G, b, bar, contact, ztanh, at, zmap, n_edges, wx, geo_f, geo_i, out):
    """Force on each of episode b's 44 cells (into `out` [44]) from its contact state and evaluated blur.

    ztanh[at:at + 2 (U + 2)]: per finger the tanh of its U = `n_edges` distinct column edges and
    its 2 sides; zmap [6]: the edge of each column's upper (3) and lower (3) side. geo_f: column centres (3),
    tip weights (4), half the pad's width; geo_i: pad cells (15), side(+z), side(-z), tip cells
    (4), back.
    """
    half_width, g0, g1, g2 = geo_f[7], geo_f[0], geo_f[1], geo_f[2]
    w = 2 * half_width
    for f in range(2):
        o = 22 * f
        normal, torque = contact[b, f, 0], contact[b, f, 1]
        if bar:
            slope = 12.0 * 1000.0 * torque / (normal * (w * w))
            wz0, wz1, wz2 = max(1.0 + slope * g0, 0.0), max(1.0 + slope * g1, 0.0), max(1.0 + slope * g2, 0.0)
            total = wz0 + wz1 + wz2
            wz0, wz1, wz2 = wz0 / total, wz1 / total, wz2 / total
            side_p, side_n = 0.0, 0.0
        else:
            z = at + f * (n_edges + 2)
            z0, z1, z2 = ztanh[z + zmap[0]], ztanh[z + zmap[1]], ztanh[z + zmap[2]]
            z3, z4, z5 = ztanh[z + zmap[3]], ztanh[z + zmap[4]], ztanh[z + zmap[5]]
            wz0 = max((0.5 * (1.0 + z0) - 0.5 * (1.0 + z3)) * (1.0 + 8.0 * torque * g0 / half_width), 0.0)
            wz1 = max((0.5 * (1.0 + z1) - 0.5 * (1.0 + z4)) * (1.0 + 8.0 * torque * g1 / half_width), 0.0)
            wz2 = max((0.5 * (1.0 + z2) - 0.5 * (1.0 + z5)) * (1.0 + 8.0 * torque * g2 / half_width), 0.0)
            side_p, side_n = 0.5 * (1.0 + ztanh[z + n_edges]), 0.5 * (1.0 + ztanh[z + n_edges + 1])
        for r in range(5):
            out[o + geo_i[3 * r]] = normal * wx[b, r] * wz0
            out[o + geo_i[3 * r + 1]] = normal * wx[b, r] * wz1
            out[o + geo_i[3 * r + 2]] = normal * wx[b, r] * wz2
        shear = 6.0 * abs(torque)
        if bar:
            out[o + geo_i[15]] = 0.05 * normal + 4.0 * max(torque, 0.0)
            out[o + geo_i[16]] = 0.05 * normal + 4.0 * max(-torque, 0.0)
        else:
            out[o + geo_i[15]] = 0.2 * normal * side_p + shear * (1.0 if torque > 0 else 0.0)
            out[o + geo_i[16]] = 0.2 * normal * side_n + shear * (1.0 if torque < 0 else 0.0)
        for t in range(4):
            out[o + geo_i[17 + t]] = G[b, 15] * geo_f[3 + t]
        out[o + geo_i[21]] = 0.02 * normal


@njit(cache=True)
def _sensor_row(S, Q, b, fsat, force, decay, sqrt_dt, white, walk, counts_max, raw):
    """Advance episode b's sensor chain (its rows of `S`) and read raw counts into `raw` [44]."""
    noise, drift, creep_gain, hysteresis = Q[b, 0], Q[b, 1], Q[b, 2], Q[b, 3]
    for i in range(force.shape[0]):
        fc = force[i]
        width = hysteresis * fc
        pl = min(max(S[b, 2, i], fc - width), fc + width)
        S[b, 2, i] = pl
        loaded = min(pl, fsat[i])
        cr = S[b, 3, i]
        cr += (creep_gain * loaded - cr) * decay
        S[b, 3, i] = cr
        base = S[b, 4, i] + drift * sqrt_dt * walk[i]
        S[b, 4, i] = base
        c = S[b, 1, i] + S[b, 0, i] * (loaded + cr) + base + noise * white[i]
        raw[i] = np.int32(min(max(_rint(c), 0.0), counts_max))


@njit(cache=True)
def _read_noise(pcg, native, noise, b, out):
    """Episode b's draws for one read into `out` [88]: 44 white noise, then 44 random walk.

    A generator the kernels draw (`native[b]`, PCG64) gives its next 88 standard normals,
    as numpy's `standard_normal((2, 44))` would; for any other numpy has put them in
    `noise[b, R - 1]` (`noise`: [B, R, 2, 44], `BatchSim._draw_noise` read by read).
    (Loops, not slice assignment or reshape: those cost seconds of compile time.)
    """
    if native[b]:
        standard_normals(pcg, b, out)
    else:
        r, k = noise.shape[1] - 1, noise.shape[3]
        for i in range(k):
            out[i] = noise[b, r, 0, i]
            out[k + i] = noise[b, r, 1, i]


@njit(cache=True)
def read_sensors(S, Q, fsat, force, decay, sqrt_dt, pcg, native, noise, counts_max, raw):
    """One read of every episode's sensor chain (`_sensor_row`): `SensorChain.read` compiled.

    Args:
        S, Q: the sensor tables (S updated). fsat: [44] the cells' saturation forces.
        force: [B, 44] cell forces (N). decay: [B] creep decay 1 - exp(-dt / tau). sqrt_dt: [B].
        pcg, native, noise: each episode's draws (`_read_noise`; pcg advanced).
        counts_max: the counts' range (float). raw: [B, 44] int32 out: the raw counts.
    """
    k = fsat.shape[0]
    draws = np.empty(2 * k)
    for b in range(force.shape[0]):
        _read_noise(pcg, native, noise, b, draws)
        _sensor_row(S, Q, b, fsat, force[b], decay[b], sqrt_dt[b], draws[:k], draws[k:], counts_max, raw[b])


@njit(cache=True)
def step_sense(
    flags,
    ints,
    F,
    state,
    G,
    wx,
    S,
    Q,
    pcg,
    native,
    noise,
    norm_offset,
    norm_scale,
    W,
    ztanh,
    contact,
    obs,
    raw,
    truth_f,
    out,
    C,
    CI,
):
    """Second half of one control step: cell forces, sensor read, normalisation, expert labels.

    Repeats the rest of the numpy reference's `BatchSim.step` for the
    running episodes, after `step_physics` and numpy's tanh of `targ`.

    Args:
        flags, ints, F, state, G: as `step_physics` (flags, ints updated).
        wx: [B, 5] pad row weights. S, Q: the sensor tables (S updated).
        pcg, native, noise: each running episode's draws for its read (`_read_noise`; pcg advanced).
        norm_offset, norm_scale: [B, 44] the normalisation.
        W, contact: from `step_physics`; ztanh: its `targ` through tanh.
        obs: [B, 44] float32, raw: [B, 44] int32: the latest frames (updated for running episodes).
        truth_f: [3, B] float32 out: knob angle, wrist angle, contact torque.
        out: [6, B] int8 out: reward, terminated, truncated, then the truth's click, slip, wall
            (0 for finished episodes).
        C: [16 + 44] wall touch torque (N·m), slip failure offset (rad), advancing threshold
            (rad), counts range, settle steps, max steps, switch (1.0) or wells (0.0), bar (1.0)
            or not, the fingertip geometry `geo_f` (8, see `_forces_row`), the cells'
            saturation forces (44).
        CI: [22 + 6] int64 the fingertip geometry `geo_i` (see `_forces_row`), then the edge
            (index into `step_physics`'s column edges) of each column's upper (3) and lower
            (3) side.
    """
    touch, slip_fail, adv, counts_max = C[0], C[1], C[2], C[3]
    settle, max_steps, switch, bar = C[4], C[5], C[6] > 0.5, C[7] > 0.5
    geo_f, fsat, geo_i, zmap = C[8:16], C[16:], CI[:22], CI[22:]
    k = fsat.shape[0]
    force, draws = np.empty(k), np.empty(2 * k)
    n_edges = zmap[0] + 1  # the distinct column edges: one more than the largest index
    for e in zmap:  # a loop: numpy's array max would cost about a second more to compile
        if e + 1 > n_edges:
            n_edges = e + 1
    j = 0  # the running episodes in order: their rows of ztanh
    for b in range(flags.shape[0]):
        ints[b, EP_T] += 1
        truth_f[0, b], truth_f[1, b], truth_f[2, b] = state[b, 0], state[b, 2], state[b, 7]
        if flags[b, DONE]:
            for r in range(6):
                out[r, b] = 0
            continue
        _forces_row(G, b, bar, contact, ztanh, j * 2 * (n_edges + 2), zmap, n_edges, wx, geo_f, geo_i, force)
        j += 1
        _read_noise(pcg, native, noise, b, draws)
        _sensor_row(S, Q, b, fsat, force, W[b, W_DECAY], W[b, W_SQRT_DT], draws[:k], draws[k:], counts_max, raw[b])
        for i in range(force.shape[0]):
            obs[b, i] = np.float32(min(max((raw[b, i] - norm_offset[b, i]) / norm_scale[b, i], -1.0), 1.0))
        # the expert labels
        th, th_max, wall_max, ep_t = state[b, 0], W[b, W_THMAX], W[b, W_WALL], ints[b, EP_T]
        click_now = not flags[b, CLICKED] and th_max >= F[b, CLICK_ANGLE]
        if click_now:
            ints[b, CLICK_STEP] = ep_t
            flags[b, CLICKED] = True
        wall = wall_max > touch
        event = 0
        if not switch and th_max >= F[b, WINDOW_HI]:
            event = SECOND_CLICK
        if wall:
            event = EXCESSIVE
        if wall_max > 0.4 * F[b, BREAK]:
            event = WALL_PUSH
        if wall_max > F[b, BREAK]:
            event = NEAR_BREAKING
        if abs(state[b, 4]) > slip_fail:
            event = SLIP
        code = ints[b, CODE]
        if event > 0 and (code == 0 or event < code):
            code = event
        stopped = ints[b, PHASE] == 2
        if stopped:
            if ints[b, STOP_STEP] < 0:
                ints[b, STOP_STEP] = ep_t
            ints[b, STOP_COUNT] += 1
        clicked = flags[b, CLICKED]
        if switch:
            in_window = clicked and wall_max <= touch
        else:
            in_window = clicked and not wall and th > F[b, WINDOW_LO] - 1e-9 and th < F[b, WINDOW_HI]
        failed = code > 0
        terminal = code == SLIP or code == NEAR_BREAKING or ints[b, STOP_COUNT] >= settle
        advancing = th - W[b, W_TH0] > adv and not terminal
        reward = -1 if failed else ((1 if in_window else (0 if advancing else -1)) if stopped else 0)
        trunc = not terminal and ep_t >= max_steps
        if terminal and not failed:
            if in_window:
                flags[b, SUCCESS] = True
            elif not switch and not th < F[b, CLICK_ANGLE]:
                code = STUCK
            else:
                code = INSUFFICIENT
        if trunc and code == 0:
            code = TIMEOUT
        ints[b, CODE] = code
        flags[b, TERMINATED] |= terminal
        flags[b, TRUNCATED] |= trunc
        flags[b, DONE] = terminal or trunc
        out[0, b], out[1, b], out[2, b] = reward, terminal, trunc
        out[3, b], out[4, b], out[5, b] = click_now, W[b, W_SLIPPED] > 0.0, wall
