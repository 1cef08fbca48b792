"""The compiled `BatchSim.step` (a mixin): two kernel calls with numpy's tanh between them."""

from __future__ import annotations

import numpy as np

from . import kernel
from .columns import TRUTH_STEP_KEYS
from .fingertip import GEO_F, GEO_I
from .pcg64 import is_pcg64, pcg_state, seed_sequence, seeded_states, uniform_doubles
from .physics import CONTROL_DT, DEG, DT, FAILURES, GRID_DEG, SLIP_FAIL_DEG, SUBSTEPS, TOUCH_NM, _GRID
from .reference_step import SENSOR_HZ, _bad_actions
from .sensor import _FSAT, COUNTS_MAX


def pad_edges(col_z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct column edges of the pad (adjacent columns share one) and each column side's edge.

    Args:
        col_z: [3] column centres (mm).

    Returns:
        zedge [U] float64, the distinct values of `col_z + 2.8` and `col_z - 2.8` (mm, each
        computed as the reference computes it); zmap [6] int64, the index in zedge of the
        upper edge of columns 0-2, then of their lower edges.
    """
    edges = [float(c + 2.8) for c in col_z] + [float(c - 2.8) for c in col_z]
    zedge = list(dict.fromkeys(edges))  # the same float to the last bit: one tanh
    return np.array(zedge), np.array([zedge.index(e) for e in edges], dtype=np.int64)


class CompiledStep:
    """`BatchSim`'s step through `kernel.step_physics` and `kernel.step_sense` (`kernel="numba"`)."""

    def _prepare_kernel(self) -> None:
        """The compiled step's scratch arrays and constants (after `reset`, `reset_rows`)."""
        n = self.n
        self._W = np.zeros((n, kernel.N_SCRATCH))
        zedge, zmap = pad_edges(GEO_F[:3])
        self._targ_width = 2 * (len(zedge) + 2)  # tanh arguments per episode
        self._targ = np.zeros(n * self._targ_width)
        self._contact = np.zeros((n, 2, 3))
        radius_m = self.spec.diameter_mm / 2000.0
        grid = [_GRID[0], GRID_DEG * DEG, len(_GRID) - 1.001, DT, DT / 0.03]
        self._K = np.array([*grid, radius_m, CONTROL_DT, SENSOR_HZ, SUBSTEPS, *zedge])
        self._C = np.concatenate(
            [
                [TOUCH_NM, SLIP_FAIL_DEG * DEG, 0.1 * DEG, COUNTS_MAX, self.settle_steps, self.max_steps],
                [float(self.spec.mechanism == "switch"), float(self.spec.shape == "bar")],
                GEO_F,
                _FSAT,
            ]
        )
        self._CI = np.concatenate([GEO_I, zmap])
        self._step_arrays = (np.empty((3, n), np.float32), np.empty((6, n), np.int8))

    def _seed_states(self, count: int) -> tuple[list, np.ndarray]:
        """The compiled step's generators, and the parameter draws of the episodes seeded here.

        An episode seeded by an int or a `SeedSequence` gets no `Generator`: its PCG64 state
        (`_pcg`) is the one `default_rng(seed)` would start from (`pcg64.seeded_states`, from
        the seed sequence's pool), and its parameter draws are made from it here
        (`pcg64.uniform_doubles`), numpy's draws bit for bit at a fraction of the cost of a
        generator. Any other seed gets `default_rng(seed)`, as in the numpy reference.

        Args:
            count: the parameter draws of an episode (`draws.draw_count`).

        Returns:
            rngs: per episode its generator, or None for the episodes seeded here.
            u: [B, draw_count] the parameter draws of those episodes (the other rows unset).
        """
        rngs, pools, rows = [], [], []
        for b, s in enumerate(self.seeds):
            seq = seed_sequence(s)
            if seq is not None:
                rngs.append(None)
                pools.append(seq.pool)
                rows.append(b)
            else:
                rngs.append(np.random.default_rng(s))
        u = np.empty((self.n, count))
        if rows:
            rows = np.array(rows, dtype=np.int64)
            states = np.empty((len(rows), 4), np.uint64)
            seeded_states(np.stack(pools), states)
            self._pcg[rows] = states
            uniform_doubles(self._pcg, rows, u)
        return rngs, u

    def _prepare_draws(self) -> None:
        """The compiled step's noise sources, after the parameter draws (at `reset`).

        The kernels draw the reads of an episode seeded here (`_seed_states`) or whose
        generator is a lent PCG64 (`draw_ahead`) from its state (`pcg64.standard_normals`,
        numpy's stream bit for bit), kept in `_pcg` ([B, 4] uint64, `_native` [B] bool); a lent
        generator gets that state back when its episode ends. A generator shared with the
        caller, or over another bit generator, is drawn by numpy read by read, as the numpy
        reference draws a shared one (`_draw_noise`, into `_noise[b, NOISE_AHEAD - 1]`):
        handing a state back and forth each step costs more than its 88 draws.
        """
        self._native = np.zeros(self.n, bool)
        if self.kernel == "numba":
            for b, g in enumerate(self.rngs):
                if g is None:
                    self._native[b] = True  # its state is already past its parameter draws
                elif is_pcg64(g) and not self._shared[b]:
                    self._native[b] = True
                    self._pcg[b] = pcg_state(g)

    def _read_compiled(self, forces: np.ndarray, dt: np.ndarray) -> np.ndarray:
        """`SensorChain.read` of every episode by `kernel.read_sensors` (the creep decay from numpy).

        Args:
            forces: [B, 44] cell forces (N). dt: [B, 1] time since the previous read (s).

        Returns:
            [B, 44] int32 raw counts.
        """
        sen, raw = self.sensor, np.empty(forces.shape, np.int32)
        decay, sqrt_dt = sen.creep_decay(dt)[:, 0], np.sqrt(dt)[:, 0]
        forces = np.ascontiguousarray(forces, dtype=np.float64)
        self._draw_noise(self._private, self._shared_rows)
        kernel.read_sensors(
            sen.S, sen.Q, _FSAT, forces, decay, sqrt_dt, self._pcg, self._native, self._noise, float(COUNTS_MAX), raw
        )
        return raw

    def _step_compiled(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`step` with the compiled kernels: two calls, numpy's tanh between them."""
        d, tac, sen = self.dyn, self.tactile, self.sensor
        m = kernel.step_physics(
            a,
            self._flags,
            self._ints,
            self._times,
            d._P,
            d.table_start,
            d.table_w,
            d.state,
            d.slipping,
            tac.G,
            sen.Q,
            self._K,
            self._W,
            self._targ,
            self._contact,
        )
        if m < 0:
            _bad_actions(a)
        if self._shared_rows:
            self._draw_noise(self._private, self._shared_rows)
        if self.spec.shape != "bar":  # a bar's forces do not depend on the blur across the pad
            targ = self._targ[: m * self._targ_width]  # the running episodes' arguments
            np.tanh(targ, out=targ)
        n = self.n
        if self.reuse_arrays:  # one pair for every step (`BatchSim(reuse_arrays=True)`)
            truth_f, out = self._step_arrays
        else:
            truth_f, out = np.empty((3, n), np.float32), np.empty((6, n), np.int8)
        kernel.step_sense(
            self._flags,
            self._ints,
            self._times,
            d.state,
            tac.G,
            tac.wx,
            sen.S,
            sen.Q,
            self._pcg,
            self._native,
            self._noise,
            self.normalise.offset,
            self.normalise.scale,
            self._W,
            self._targ,
            self._contact,
            self.obs,
            self.raw,
            truth_f,
            out,
            self._C,
            self._CI,
        )
        self.t += 1
        self._truth_tables, self._truth_dict = (truth_f, out), None  # `truth` builds its dict when asked
        flags = out.view(bool)
        return self.obs.copy(), out[0], flags[1], flags[2]

    @property
    def truth(self) -> dict[str, np.ndarray]:
        """The latest step's ground truth, `TRUTH_STEP_KEYS` -> [B] (float32 angles and torque, bool events)."""
        if self._truth_dict is None:
            truth_f, out = self._truth_tables
            self._truth_dict = dict(zip(TRUTH_STEP_KEYS, (*truth_f, *out[3:].view(bool))))
        return self._truth_dict

    @truth.setter
    def truth(self, value: dict[str, np.ndarray]) -> None:
        self._truth_dict = value

    def episode_info(self, b: int) -> dict:
        """Episode b's `success`, `failure`, `click_step` and step truth (`TRUTH_STEP_KEYS`) as Python values."""
        ints = self._ints[b]
        code = int(ints[kernel.CODE])
        info = {
            "success": bool(self._flags[b, kernel.SUCCESS]),
            "failure": FAILURES[code - 1] if code else None,
            "click_step": int(ints[kernel.CLICK_STEP]),
        }
        if self.kernel == "numba" and self._truth_dict is None:  # the compiled step's tables: one read each
            truth_f, out = self._truth_tables
            info.update(zip(TRUTH_STEP_KEYS, truth_f[:, b].tolist() + out[3:, b].view(bool).tolist()))
        else:
            info.update((k, self.truth[k][b].item()) for k in TRUTH_STEP_KEYS)
        return info

    @property
    def period(self) -> dict[str, np.ndarray]:
        """The last control period's summary per episode (copies): `th_max` (largest knob angle,
        rad), `wall_max` (largest wall torque, N·m), `slipped` (the pads slid); meaningful for the
        episodes that were running in it."""
        if self.kernel == "numpy":
            return {k: v.copy() for k, v in self._period.items()}
        W = self._W
        return {
            "th_max": W[:, kernel.W_THMAX].copy(),
            "wall_max": W[:, kernel.W_WALL].copy(),
            "slipped": W[:, kernel.W_SLIPPED] > 0.0,
        }
