"""The compiled simulator core (numba): the 1 kHz substeps, the cell forces, the sensor read.

`BatchSim` runs either this kernel (the default) or the numpy reference it
was written from (`KnobDynamics.advance_numpy`, `Tactile.forces`,
`SensorChain.read`); choose with `kernel="numba"|"numpy"` or the
`HAPTIC_CLICK_KERNEL` environment variable. The kernels loop over episodes
and substeps on plain float64 arrays that the callers allocate once, and they
repeat the reference's floating-point operations in the reference's order, so
the physics (angles, torques, labels) is bit for bit the numpy result. The
two transcendental functions where numpy's SIMD loops and the C library
differ in the last bit stay in numpy: the tanh of the cover blur
`fingertip._phi` is evaluated by numpy between `contact_args` (which computes
its argument) and `cell_forces` (which finishes it), and the creep
decay `1 - exp(-dt / tau)` is passed to `sensor_read`. All random draws stay
in numpy too (the kernels take the pre-drawn noise), so the seeds' streams do
not depend on the kernel.

The functions are compiled on first use and cached on disk (`cache=True`,
next to this file in `__pycache__`; numba falls back to a per-user cache
directory when that is not writable).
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
SUBSTEP_KEYS = ("k_s", "slip_kinetic", "slip_limit", "wall", "wall_lo", "k_w", "b_w", "friction",
                "damping", "inv_j", "w2", "zw")
# columns of the mechanical state matrix (`KnobDynamics.state`)
STATE_KEYS = ("th", "om", "thg", "omg", "delta", "ring", "ring_v", "tc")


@njit(cache=True)
def advance(P, table, grid0, grid_step, x_max, state, slipping, cmd, dt, omg_gain, hist, wall_max,
            th_max, slipped):
    """Run the substeps of one control period for every episode (in place).

    Args:
        P: [B, 12] parameters, columns `SUBSTEP_KEYS`.
        table: [B, G] tabulated detent torque.
        grid0: first grid angle (rad); grid_step: grid spacing (rad); x_max: largest grid index used.
        state: [B, 8] mechanical state, columns `STATE_KEYS` (updated).
        slipping: [B] bool, the pads were sliding at the last substep (updated).
        cmd: [B] commanded wrist speed (rad/s).
        dt: physics step (s); omg_gain: dt over the wrist loop's time constant.
        hist: [B, 4, S] out: th, thg, ring, omg after every substep (S substeps).
        wall_max, th_max: [B] out: largest |wall torque| and knob angle of the period.
        slipped: [B] bool out: the pads slid at some substep.
    """
    n_sub, n = hist.shape[2], P.shape[0]
    for b in range(n):
        wall_max[b], th_max[b], slipped[b] = 0.0, state[b, 0], False
    # substeps outside, episodes inside: the episodes' independent chains overlap in the CPU
    for k in range(n_sub):
        for b in range(n):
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
            t0 = table[b, i]
            det = t0 + f * (table[b, i + 1] - t0)
            acc = (tc - det - tw - fr - P[b, 8] * om) * P[b, 9]
            om = om + acc * dt
            th = th + om * dt
            ring_v += (P[b, 10] * (tc - ring) - P[b, 11] * ring_v) * dt
            ring += ring_v * dt
            wall_max[b] = max(wall_max[b], abs(tw))
            th_max[b] = max(th_max[b], th)
            state[b, 0], state[b, 1], state[b, 2], state[b, 3] = th, om, thg, omg
            state[b, 4], state[b, 5], state[b, 6], state[b, 7] = delta, ring, ring_v, tc
            hist[b, 0, k], hist[b, 1, k], hist[b, 2, k], hist[b, 3, k] = th, thg, ring, omg


# columns of the grasp matrix (`Tactile.G`)
GRASP_KEYS = ("direction", "normal0", "offset", "offset_angle", "k_grip", "vib_n", "vib_hz", "vib_phase",
              "shear", "z0_1", "z0_2", "x_a", "x_b", "tilt", "sigma", "axial")
N_ARGS = 38  # per finger: 15 x 2 along x, 3 x 2 across z, 2 side cells


@njit(cache=True)
def contact_args(G, radius_m, thg, ring, turning, time_s, vib, xk, col_z_hi, col_z_lo, args, contact):
    """The contact state of both fingers and the tanh arguments of the cover blur `_phi`.

    Args:
        G: [B, 16] grasp parameters, columns `GRASP_KEYS`.
        radius_m: the knob's contact radius (m).
        thg, ring, turning, time_s: [B] wrist angle, fingertip torque, wrist speed fraction, sample time.
        vib: apply the gear-mesh vibration (`turning`, `time_s` are read only then).
        xk: [15] sample points along x (mm); col_z_hi, col_z_lo: [3] column edges (mm).
        args: [B, 2, 38] out: per finger, the tanh argument of `_phi(x)` at its 38 inputs x.
        contact: [B, 2, 3] out: normal force, torque carried, contact line z_c per finger.
    """
    two_pi = 2 * np.pi
    x = np.empty(N_ARGS)
    for b in range(G.shape[0]):
        direction, offset, oa = G[b, 0], G[b, 2], G[b, 3]
        turn = direction * thg[b]
        ey = offset * (math.cos(oa - turn) - math.cos(oa))
        ez = offset * (math.sin(oa - turn) - math.sin(oa))
        normal = G[b, 1] + G[b, 4] * ey
        if vib:
            normal = normal + turning[b] * G[b, 5] * math.sin(two_pi * G[b, 6] * time_s[b] + G[b, 7])
        normal = max(normal, 0.2)
        per_finger = 0.5 * direction * ring[b]
        roll = G[b, 8] * per_finger / (2 * radius_m) * 0.5
        x_a, x_b, s = G[b, 11], G[b, 12], G[b, 14]
        for f in range(2):
            z_c = G[b, 9 + f] + (1.0 - 2.0 * f) * ez + roll
            contact[b, f, 0], contact[b, f, 1], contact[b, f, 2] = normal, per_finger, z_c
            for j in range(15):
                x[j] = (xk[j] - x_a) / s
                x[15 + j] = (xk[j] - x_b) / s
            for c in range(3):
                x[30 + c] = (col_z_hi[c] - z_c) / s
                x[33 + c] = (col_z_lo[c] - z_c) / s
            x[36] = (z_c - 6.0) / 2.0
            x[37] = (-z_c - 6.0) / 2.0
            for j in range(N_ARGS):  # fingertip._phi up to its tanh
                args[b, f, j] = 0.7978845608 * (x[j] + 0.044715 * (x[j] * x[j] * x[j]))


@njit(cache=True)
def cell_forces(G, bar, contact, tanh, xk, col_z, pad, side_p, side_n, tip, tip_w, back, half_width, out):
    """Force on each of the 44 cells from the contact state and the evaluated blur.

    Args:
        G: [B, 16] grasp parameters, columns `GRASP_KEYS`.
        bar: the knob is a bar (a full-width patch) rather than a line contact.
        contact: [B, 2, 3] from `contact_args`.
        tanh: [B, 2, 38] tanh of `contact_args`'s arguments.
        xk: [15] sample points along x; col_z: [3] column centres (mm).
        pad: [15] pad cell indices; side_p, side_n, back: cell indices; tip: [4] indices, tip_w: [4] weights.
        half_width: half the pad's width across z (mm).
        out: [B, 44] out: cell forces (N); cells of the second finger follow the first's.
    """
    w = 2 * half_width
    wx = np.empty(5)
    wz = np.empty(3)
    dens = np.empty(15)
    phi = np.empty(N_ARGS)
    for b in range(G.shape[0]):
        x_a, x_b, tilt, axial = G[b, 11], G[b, 12], G[b, 13], G[b, 15]
        mid = 0.5 * (x_a + x_b)
        span = max(x_b - x_a, 0.5)
        for f in range(2):
            o = 22 * f
            normal, torque = contact[b, f, 0], contact[b, f, 1]
            for j in range(N_ARGS):
                phi[j] = 0.5 * (1.0 + tanh[b, f, j])
            for j in range(15):
                dens[j] = max((phi[j] - phi[15 + j]) * (1.0 + tilt * (xk[j] - mid)), 0.0)
            for r in range(5):
                wx[r] = (dens[3 * r] + dens[3 * r + 1] + dens[3 * r + 2]) / 3 * 6.0 / span
            if bar:
                slope = 12.0 * 1000.0 * torque / (normal * w ** 2)
                for c in range(3):
                    wz[c] = max(1.0 + slope * col_z[c], 0.0)
                total = wz[0] + wz[1] + wz[2]
                for c in range(3):
                    wz[c] = wz[c] / total
            else:
                for c in range(3):
                    wz[c] = max((phi[30 + c] - phi[33 + c])
                                * (1.0 + 8.0 * torque * col_z[c] / half_width), 0.0)
            for r in range(5):
                for c in range(3):
                    out[b, o + pad[3 * r + c]] = normal * wx[r] * wz[c]
            shear = 6.0 * abs(torque)
            if bar:
                out[b, o + side_p] = 0.05 * normal + 4.0 * max(torque, 0.0)
                out[b, o + side_n] = 0.05 * normal + 4.0 * max(-torque, 0.0)
            else:
                out[b, o + side_p] = 0.2 * normal * phi[36] + shear * (1.0 if torque > 0 else 0.0)
                out[b, o + side_n] = 0.2 * normal * phi[37] + shear * (1.0 if torque < 0 else 0.0)
            for t in range(4):
                out[b, o + tip[t]] = axial * tip_w[t]
            out[b, o + back] = 0.02 * normal


@njit(cache=True)
def sensor_read(gain_cpn, offset, noise, drift, creep_gain, hysteresis, fsat, play, creep, baseline,
                force, decay, sqrt_dt, white, walk, counts_max, raw):
    """Advance the sensor chain of every episode and read raw counts (in place).

    Args:
        gain_cpn: [B, 44] gain times counts per newton; offset: [B, 44] counts.
        noise, drift, creep_gain, hysteresis: [B] per-episode amplitudes.
        fsat: [44] saturation force (N).
        play, creep, baseline: [B, 44] chain state (updated).
        force: [B, 44] true cell forces (N).
        decay: [B] creep decay `1 - exp(-dt / tau)`; sqrt_dt: [B] square root of the time since the last read.
        white, walk: [B, 44] standard normal draws.
        counts_max: the 16-bit range.
        raw: [B, 44] int32 out: raw counts.
    """
    for b in range(force.shape[0]):
        for i in range(force.shape[1]):
            fc = force[b, i]
            width = hysteresis[b] * fc
            pl = min(max(play[b, i], fc - width), fc + width)
            play[b, i] = pl
            loaded = min(pl, fsat[i])
            cr = creep[b, i]
            cr += (creep_gain[b] * loaded - cr) * decay[b]
            creep[b, i] = cr
            base = baseline[b, i] + drift[b] * sqrt_dt[b] * walk[b, i]
            baseline[b, i] = base
            c = offset[b, i] + gain_cpn[b, i] * (loaded + cr) + base + noise[b] * white[b, i]
            raw[b, i] = np.int32(min(max(np.rint(c), 0.0), counts_max))
