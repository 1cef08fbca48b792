"""The compiled simulator core (numba): one control step in two calls, and its parts.

`BatchSim` runs either this kernel (the default) or the numpy reference it
was written from (`KnobDynamics.advance_numpy`, `Tactile.forces`,
`SensorChain.read`, the label logic of `BatchSim.step`); choose with
`kernel="numba"|"numpy"` or the `HAPTIC_CLICK_KERNEL` environment variable.

A control step is `step_physics` (the phase, the 50 substeps at 1 kHz, the
contact state at the sensor's sample instant, the sample clock), then
numpy's tanh of the cover blur's arguments and exp of the creep decay's,
then `step_sense` (the cell forces, the sensor chain, the normalisation,
the expert labels and the episode records), over per-episode tables the
callers allocate once (`FLAG_KEYS`, `INT_KEYS`, `TIME_KEYS` and the
matrices of the parts). The kernels repeat the reference's floating-point
operations in the reference's order, so the episodes (frames, labels,
truth) are the numpy result bit for bit. The two transcendental functions
where numpy's SIMD loops and the C library differ in the last bit stay in
numpy: the tanh of the cover blur `fingertip._phi` (only the 8 arguments per
finger that move with the contact line change from step to step; the 30
along the pad are fixed by the grasp, evaluated once per episode by
`pad_args` / `pad_weights`) and the creep decay `1 - exp(-dt / tau)`. All
random draws stay in numpy too (the kernels read pre-drawn noise), so the
seeds' streams do not depend on the kernel. Finished episodes are not
advanced by the compiled step (their state is no longer observable: the
reference repeats their last frame and truth).

The functions are compiled on first use and cached on disk (`cache=True`,
next to this file in `__pycache__`; numba falls back to a per-user cache
directory when that is not writable). The per-row helpers (`_substep`,
`_contact_row`, `_forces_row`, `_sensor_row`) are inlined into the loops that
call them.
"""

from __future__ import annotations

import math
import os

import numpy as np
from numba import njit

KERNELS = ("numba", "numpy")
ENV_VAR = "HAPTIC_CLICK_KERNEL"


def resolve_kernel(kernel: str | None = None) -> str:
    """The kernel to use: `kernel` if given, else `$HAPTIC_CLICK_KERNEL`, else "numba".

    Raises:
        ValueError: for any other name.
    """
    name = kernel if kernel is not None else os.environ.get(ENV_VAR, "numba")
    if name not in KERNELS:
        source = "kernel" if kernel is not None else f"${ENV_VAR}"
        raise ValueError(f"{source} must be 'numba' or 'numpy', got {name!r}")
    return name


# columns of the substep parameter matrix (`physics.substep_params`)
SUBSTEP_KEYS = (
    "k_s",
    "slip_kinetic",
    "slip_limit",
    "wall",
    "wall_lo",
    "k_w",
    "b_w",
    "friction",
    "damping",
    "inv_j",
    "w2",
    "zw",
)
# columns of the mechanical state matrix (`KnobDynamics.state`)
STATE_KEYS = ("th", "om", "thg", "omg", "delta", "ring", "ring_v", "tc")


# columns of `BatchSim`'s per-episode tables, read and written by `step_physics` / `step_sense`
FLAG_KEYS = ("done", "clicked", "success", "terminated", "truncated")
INT_KEYS = ("phase", "step_index", "ep_t", "click_step", "stop_step", "stop_count", "code")
TIME_KEYS = ("phase_t0", "last_sample", "speed", "click_angle", "window_lo", "window_hi", "break")
# columns of the sensor tables: [B, 5, 44] (`SensorChain.S`) and [B, 5] (`SensorChain.Q`)
SENSOR_ROWS = ("gain_cpn", "offset", "play", "creep", "baseline")
SENSOR_SCALARS = ("noise", "drift", "creep", "hysteresis", "creep_tau")
DONE, CLICKED, SUCCESS, TERMINATED, TRUNCATED = range(5)
PHASE, STEP_INDEX, EP_T, CLICK_STEP, STOP_STEP, STOP_COUNT, CODE = range(7)
PHASE_T0, LAST_SAMPLE, SPEED, CLICK_ANGLE, WINDOW_LO, WINDOW_HI, BREAK = range(7)
# columns of the per-step scratch W [B, 11] handed from `step_physics` to `step_sense`
W_THG, W_RING, W_OMG, W_WALL, W_THMAX, W_TH0, W_SQRT_DT, W_SLIPPED = range(8)
N_SCRATCH = 8
# failure codes: 1 + the index in `physics.FAILURES` (checked there)
SLIP, NEAR_BREAKING, WALL_PUSH, EXCESSIVE, SECOND_CLICK, STUCK, INSUFFICIENT, TIMEOUT = range(1, 9)
N_ZARGS = 8  # per finger, the blur arguments that move with the contact line: 3 + 3 column edges, 2 sides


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
    for j in range(m):
        b = rows[j]
        wall_max[b], th_max[b], slipped[b] = 0.0, state[b, 0], False
    # substeps outside, episodes inside: the episodes' independent chains overlap in the CPU
    for k in range(n_sub):
        for jj in range(m):
            b = rows[jj]
            th, om, thg, omg = state[b, 0], state[b, 1], state[b, 2], state[b, 3]
            delta, ring, ring_v = state[b, 4], state[b, 5], state[b, 6]
            k_s, kin = P[b, 0], P[b, 1]
            omg += (cmd[b] - omg) * omg_gain
            thg += omg * dt
            twist = thg - th - delta
            tc = k_s * twist
            over = abs(tc) > (kin if slipping[b] else P[b, 2])
            slipping[b] = over
            if over:
                tc = (1.0 if twist > 0.0 else (-1.0 if twist < 0.0 else 0.0)) * kin
                delta = thg - th - tc / k_s
                slipped[b] = True
            pen = max(th - P[b, 3], 0.0) + min(th - P[b, 4], 0.0)
            tw = P[b, 5] * pen + P[b, 6] * om if pen != 0.0 else 0.0
            fr = P[b, 7] * om / math.sqrt(om * om + 4e-4)
            x = min(max((th - grid0) / grid_step, 0.0), x_max)
            i = int(x)
            f = x - i
            j = i - tab0[b]  # the table's window (zero outside)
            t0 = table[b, j] if j >= 0 and j < w else 0.0
            t1 = table[b, j + 1] if j + 1 >= 0 and j + 1 < w else 0.0
            det = t0 + f * (t1 - t0)
            acc = (tc - det - tw - fr - P[b, 8] * om) * P[b, 9]
            om = om + acc * dt
            th = th + om * dt
            ring_v += (P[b, 10] * (tc - ring) - P[b, 11] * ring_v) * dt
            ring += ring_v * dt
            state[b, 0], state[b, 1], state[b, 2], state[b, 3] = th, om, thg, omg
            state[b, 4], state[b, 5], state[b, 6], state[b, 7] = delta, ring, ring_v, tc
            wall_max[b] = max(wall_max[b], abs(tw))
            th_max[b] = max(th_max[b], th)
            if k == idx[b]:
                keep[b, 0], keep[b, 1], keep[b, 2] = thg, ring, omg
            if record:
                hist[b, 0, k], hist[b, 1, k], hist[b, 2, k], hist[b, 3, k] = th, thg, ring, omg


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


# columns of the grasp matrix (`Tactile.G`)
GRASP_KEYS = (
    "direction",
    "normal0",
    "offset",
    "offset_angle",
    "k_grip",
    "vib_n",
    "vib_hz",
    "vib_phase",
    "shear",
    "z0_1",
    "z0_2",
    "x_a",
    "x_b",
    "tilt",
    "sigma",
    "axial",
)


@njit(cache=True)
def _contact_row(G, b, radius_m, thg, ring, turning, time_s, col_z, zargs, contact):
    """Episode b's rows of `contact_args`: its fingers' contact state and the blur arguments that move with it."""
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
    for f in range(2):
        z_c = G[b, 9 + f] + (1.0 - 2.0 * f) * ez + roll
        contact[b, f, 0], contact[b, f, 1], contact[b, f, 2] = normal, per_finger, z_c
        for c in range(3):
            x = (col_z[c] + 2.8 - z_c) / s
            zargs[b, f, c] = 0.7978845608 * (x + 0.044715 * (x * x * x))
            x = (col_z[c] - 2.8 - z_c) / s
            zargs[b, f, 3 + c] = 0.7978845608 * (x + 0.044715 * (x * x * x))
        x = (z_c - 6.0) / 2.0
        zargs[b, f, 6] = 0.7978845608 * (x + 0.044715 * (x * x * x))
        x = (-z_c - 6.0) / 2.0
        zargs[b, f, 7] = 0.7978845608 * (x + 0.044715 * (x * x * x))


@njit(cache=True)
def _forces_row(G, b, bar, contact, ztanh, wx, geo_f, geo_i, out):
    """Force on each of episode b's 44 cells (into `out` [44]) from its contact state and evaluated blur.

    geo_f: column centres (3), tip weights (4), half the pad's width; geo_i: pad cells (15),
    side(+z), side(-z), tip cells (4), back.
    """
    half_width, g0, g1, g2 = geo_f[7], geo_f[0], geo_f[1], geo_f[2]
    w = 2 * half_width
    for f in range(2):
        o = 22 * f
        normal, torque, z = contact[b, f, 0], contact[b, f, 1], ztanh[b, f]
        if bar:
            slope = 12.0 * 1000.0 * torque / (normal * w**2)
            wz0, wz1, wz2 = max(1.0 + slope * g0, 0.0), max(1.0 + slope * g1, 0.0), max(1.0 + slope * g2, 0.0)
            total = wz0 + wz1 + wz2
            wz0, wz1, wz2 = wz0 / total, wz1 / total, wz2 / total
        else:
            wz0 = max((0.5 * (1.0 + z[0]) - 0.5 * (1.0 + z[3])) * (1.0 + 8.0 * torque * g0 / half_width), 0.0)
            wz1 = max((0.5 * (1.0 + z[1]) - 0.5 * (1.0 + z[4])) * (1.0 + 8.0 * torque * g1 / half_width), 0.0)
            wz2 = max((0.5 * (1.0 + z[2]) - 0.5 * (1.0 + z[5])) * (1.0 + 8.0 * torque * g2 / half_width), 0.0)
        for r in range(5):
            out[o + geo_i[3 * r]] = normal * wx[b, r] * wz0
            out[o + geo_i[3 * r + 1]] = normal * wx[b, r] * wz1
            out[o + geo_i[3 * r + 2]] = normal * wx[b, r] * wz2
        shear = 6.0 * abs(torque)
        if bar:
            out[o + geo_i[15]] = 0.05 * normal + 4.0 * max(torque, 0.0)
            out[o + geo_i[16]] = 0.05 * normal + 4.0 * max(-torque, 0.0)
        else:
            side_p, side_n = 0.5 * (1.0 + ztanh[b, f, 6]), 0.5 * (1.0 + ztanh[b, f, 7])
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
def step_physics(a, flags, ints, F, P, tab0, table, state, slipping, G, Q, K, n_sub, W, E, zargs, contact):
    """First half of one control step of the running episodes: phase, substeps, contact, sample clock.

    Repeats `BatchSim.step` of the numpy reference up to the cover blur's tanh
    (evaluated next by numpy, on `zargs`) and the creep decay's exp (on `E`).
    Finished episodes are left as they are.

    Args:
        a: [B] int64 actions; nothing is changed if one is not 0, 1 or 2.
        flags, ints, F: [B, .] bool / int64 / float64 episode tables, columns `FLAG_KEYS`,
            `INT_KEYS`, `TIME_KEYS` (updated).
        P, tab0, table, state, slipping: as `advance` (state, slipping updated).
        G: [B, 16] grasp matrix; Q: [B, 5] sensor amplitudes (`SENSOR_SCALARS`).
        K: [11] grid start, grid step, largest grid index, physics dt, wrist gain, contact radius,
            control period, sensor rate, the 3 pad column centres.
        n_sub: substeps per control period.
        W: [B, 8] out: the period's summary (columns `W_*`) for `step_sense`.
        E: [B] out: -dt / tau of the creep decay; zargs: [B, 2, 8], contact: [B, 2, 3] out: `contact_args`.

    Returns:
        -1, or the index of the first invalid action.
    """
    n = a.shape[0]
    for b in range(n):
        if a[b] < 0 or a[b] > 2:
            return b
    grid0, grid_step, x_max, dt, omg_gain, radius_m, control_dt, sensor_hz = K[:8]
    ibuf, fbuf = np.empty((2, n), dtype=np.int64), np.empty((4, n))
    rows, idx = ibuf[0], ibuf[1]
    cmd, wall_max, th_max, slipped = fbuf[0], fbuf[1], fbuf[2], fbuf[3]
    m = 0
    for b in range(n):
        if flags[b, DONE]:
            E[b] = 0.0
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
    col_z = K[8:11]
    for j in range(m):
        b = rows[j]
        si = ints[b, STEP_INDEX]
        time_s = si * control_dt + (idx[b] + 1) * dt
        _contact_row(
            G, b, radius_m, W[b, W_THG], W[b, W_RING], W[b, W_OMG] / F[b, SPEED], time_s, col_z, zargs, contact
        )
        t0 = F[b, PHASE_T0]
        sample = t0 + math.floor(((si + 1) * control_dt - t0) * sensor_hz) / sensor_hz
        dts = max(sample - F[b, LAST_SAMPLE], 0.0)
        F[b, LAST_SAMPLE] = sample
        ints[b, STEP_INDEX] = si + 1
        E[b] = -dts / Q[b, 4]
        W[b, W_SQRT_DT], W[b, W_WALL] = math.sqrt(dts), wall_max[b]
        W[b, W_THMAX], W[b, W_SLIPPED] = th_max[b], slipped[b]  # slipped: 1.0 or 0.0
    return -1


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
    fsat,
    noise,
    noise_at,
    norm_offset,
    norm_scale,
    W,
    E,
    zargs,
    contact,
    obs,
    raw,
    truth_f,
    truth_b,
    out,
    K2,
    geo_f,
    geo_i,
):
    """Second half of one control step: cell forces, sensor read, normalisation, expert labels.

    Repeats the rest of the numpy reference's `BatchSim.step` for the
    running episodes, after `step_physics` and numpy's tanh of `zargs` and
    exp of `E`.

    Args:
        flags, ints, F, state, G: as `step_physics` (flags, ints updated).
        wx: [B, 5] pad row weights. S, Q: the sensor tables (S updated); fsat: [44] saturation forces.
        noise: [B, R, 2, 44] standard normal draws read ahead; noise_at: [B] int64 next read (updated).
            This step's draws are `noise[b, min(noise_at[b], R - 1)]` (white noise, random walk).
        norm_offset, norm_scale: [B, 44] the normalisation.
        W, E, zargs, contact: from `step_physics`, E and zargs through exp and tanh.
        obs: [B, 44] float32, raw: [B, 44] int32: the latest frames (updated for running episodes).
        truth_f: [3, B] float32 out: knob angle, wrist angle, contact torque.
        truth_b: [3, B] bool out: click, slip, wall (False for finished episodes).
        out: [3, B] int8 out: reward, terminated, truncated (0 for finished episodes).
        K2: [8] wall touch torque (N·m), slip failure offset (rad), advancing threshold (rad),
            counts range, settle steps, max steps, switch (1.0) or wells (0.0), bar (1.0) or not.
        geo_f, geo_i: the fingertip geometry (see `_forces_row`).
    """
    touch, slip_fail, adv, counts_max = K2[0], K2[1], K2[2], K2[3]
    settle, max_steps, switch, bar = K2[4], K2[5], K2[6] > 0.5, K2[7] > 0.5
    ahead = noise.shape[1]
    force = np.empty(fsat.shape[0])
    for b in range(flags.shape[0]):
        ints[b, EP_T] += 1
        slot = min(noise_at[b], ahead - 1)
        noise_at[b] += 1
        truth_f[0, b], truth_f[1, b], truth_f[2, b] = state[b, 0], state[b, 2], state[b, 7]
        if flags[b, DONE]:
            truth_b[0, b], truth_b[1, b], truth_b[2, b] = False, False, False
            out[0, b], out[1, b], out[2, b] = 0, 0, 0
            continue
        _forces_row(G, b, bar, contact, zargs, wx, geo_f, geo_i, force)
        _sensor_row(
            S, Q, b, fsat, force, 1.0 - E[b], W[b, W_SQRT_DT], noise[b, slot, 0], noise[b, slot, 1], counts_max, raw[b]
        )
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
        truth_b[0, b], truth_b[1, b], truth_b[2, b] = click_now, W[b, W_SLIPPED] > 0.0, wall
        out[0, b], out[1, b], out[2, b] = reward, terminal, trunc
