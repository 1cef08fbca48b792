"""Batched knob physics at 1 kHz: the grasp, the knob, the click, the labels.

One `BatchSim` steps B episodes at once (state arrays of shape [B]); each
episode draws its own knob and grasp variation from its own
`numpy.random.Generator`, so a batch of one gives exactly what a bigger batch
gives for that episode's seed. Per 50 ms control step the physics runs 50
substeps of

    J θ'' = τ_c − τ_detent(θ) − τ_wall(θ) − T_c·sat(θ'/ω_c) − b θ'
    τ_c   = k_s (θ_g − θ − δ)     sticking while |τ_c| ≤ τ_s, else sliding at τ_k

with the wrist angle θ_g following the commanded phase, and a fingertip
oscillator (8-20 Hz, damping 0.1-0.3) that rings when the click releases the
twist. The tactile frame is read at 35 Hz from the state at the latest sample
instant (`tactile.py`).
"""

from __future__ import annotations

import numpy as np

from . import kernel
from .kernel import STATE_KEYS, SUBSTEP_KEYS, resolve_kernel
from .detent import (  # noqa: F401  (the detent tables' names, as before they moved)
    GRID_DEG,
    GRID_HI_DEG,
    GRID_LO_DEG,
    _GRID,
    detent_support,
    detent_table,
    detent_tables,
    detent_windows,
    stack_params,
    widen,
    window_value,
)
from .knobs import DEG, KnobSpec

DT = 0.001  # physics step (s)
CONTROL_DT = 0.05  # control period (s), 20 Hz
SUBSTEPS = 50
PHASES = ("hold", "rotate", "stop")  # the phases a_t = 0, 1, 2 a controller asks for
SLIP_FAIL_DEG = 3.0
TOUCH_NM = 0.004  # wall torque that counts as having reached the wall

FAILURES = (
    "slip",
    "near_breaking",
    "wall_push",
    "excessive_rotation",
    "second_click",
    "stuck",
    "insufficient_rotation",
    "timeout",
)
"""Failure reasons, most severe first for the events that can upgrade."""


def _pick(cond, a: float, b: float):
    """`a if cond else b`, elementwise when `cond` is an array (a `draws.BatchDraws` draw)."""
    return np.where(cond, a, b) if isinstance(cond, np.ndarray) else (a if cond else b)


def draw_knob_params(spec: KnobSpec, rng: np.random.Generator) -> dict[str, float]:
    """One episode's knob and grasp variation (all randomness from `rng`).

    With a `draws.BatchDraws` for `rng` it gives B episodes at once ([B] arrays,
    each the value the episode's own generator gives, bit for bit).

    Returns:
        dict of floats (SI units, angles in rad) used by `BatchSim`.
    """
    v = spec.variation
    jit = lambda x, s=v: x * rng.uniform(1.0 - s, 1.0 + s)  # noqa: E731
    p: dict[str, float] = {}
    p["normal"] = rng.uniform(*spec.grasp_force_n)
    # pad compliance: the finger-knob coupling stiffens with the grasp force, N·m/rad
    p["k_s"] = rng.uniform(*spec.stiffness_per_n) * p["normal"]
    # the knob's unknown rest position: free travel before the mechanism starts
    p["free_travel"] = rng.uniform(*spec.free_travel_deg) * DEG
    if spec.mechanism == "switch":
        on_side = rng.random() < 0.5  # starts at the "on" end and turns back
        p["direction"] = _pick(on_side, -1.0, 1.0)
        p["click_start"] = jit(spec.click_start_deg, 0.3) * DEG + p["free_travel"]
        p["click_width"] = jit(spec.click_width_deg, 0.5 * v) * DEG
        frac = spec.peak_fraction - _pick(on_side, 0.12, 0.0)
        p["peak_fraction"] = np.clip(jit(frac, 0.5 * v), 0.5, 0.9)
        p["detent_peak"] = jit(spec.detent_peak_nm * _pick(on_side, 0.8, 1.0))
        # snap-through: the torque must fall faster than the coupling, 1.5 peak / snap > k_s
        p["snap"] = np.minimum(rng.uniform(0.3, 0.8) * DEG, 0.7 * 1.5 * p["detent_peak"] / p["k_s"])
        p["wall"] = (
            p["click_start"]
            + p["click_width"]
            + (spec.wall_deg - spec.click_start_deg - spec.click_width_deg) * DEG * rng.uniform(0.8, 1.2)
        )
        p["click_angle"] = p["click_start"] + p["peak_fraction"] * p["click_width"] + p["snap"]
        p["window_lo"], p["window_hi"] = p["click_angle"], p["wall"]
    else:
        p["direction"] = 1.0
        p["spacing"] = spec.click_width_deg * DEG
        p["capture"] = jit(spec.capture_deg, 0.5 * v) * DEG
        p["detent_peak"] = jit(spec.detent_peak_nm)
        p["snap"] = np.minimum(rng.uniform(0.5, 1.5) * DEG, 0.7 * p["detent_peak"] / p["k_s"])
        p["wall"] = spec.wall_deg * DEG + p["free_travel"]
        k = spec.target_well
        p["click_angle"] = (k - 1) * p["spacing"] + p["capture"] + p["free_travel"]
        p["window_lo"] = k * p["spacing"] - p["capture"] + p["free_travel"]
        p["window_hi"] = k * p["spacing"] + p["capture"] + p["free_travel"]
    p["wall_lo"] = -rng.uniform(0.5, 2.0) * DEG
    p["inertia"] = jit(spec.inertia)
    p["friction"] = jit(spec.friction_nm)
    p["damping"] = 2 * 0.3 * np.sqrt(p["k_s"] * p["inertia"])
    p["k_w"] = rng.uniform(10.0, 50.0)  # wall stiffness, N·m/rad
    p["b_w"] = 2 * 0.5 * np.sqrt(p["k_w"] * p["inertia"])
    p["break"] = jit(spec.break_torque_nm)
    mu = rng.uniform(*spec.mu_s)
    if spec.shape == "bar":
        # torque carried by the pads' moment: an edge lifts at N W / 3 (both fingers); the
        # bar rolls out of the lifted pads at about twice that
        p["slip_limit"] = p["normal"] * 0.0168 / 3.0 * 2.0 * rng.uniform(0.9, 1.1)
    else:
        p["slip_limit"] = 2.0 * mu * p["normal"] * spec.diameter_mm / 2000.0
    p["slip_kinetic"] = 0.8 * p["slip_limit"]
    p["ring_w"] = 2 * np.pi * rng.uniform(8.0, 20.0)
    p["ring_zeta"] = rng.uniform(0.1, 0.3)
    p["speed"] = jit(spec.rotation_speed_dps, spec.speed_spread) * DEG
    return p


def substep_params(p: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The [B] parameters of the substep loop (both kernels), with the derived ones.

    Args:
        p: stacked knob parameters (`draw_knob_params`, [B] each).

    Returns:
        dict with the keys of `kernel.SUBSTEP_KEYS`: `p`'s own, plus the inverse
        inertia `inv_j`, the ring's squared frequency `w2` and its damping `zw`.
    """
    out = {k: p[k] for k in SUBSTEP_KEYS if k in p}
    out["inv_j"] = 1.0 / p["inertia"]
    out["w2"], out["zw"] = p["ring_w"] ** 2, 2 * p["ring_zeta"] * p["ring_w"]
    return out


def _state_row(i: int, doc: str) -> property:
    def get(self) -> np.ndarray:
        return self.state[:, i]

    def set(self, value: np.ndarray) -> None:
        self.state[:, i] = value

    return property(get, set, doc=doc)


class KnobDynamics:
    """The mechanical state of B episodes and its 1 kHz integration.

    Args:
        spec: the knob.
        params: list of B dicts from `draw_knob_params` (or the stacked [B] arrays).
        kernel: "numba" (compiled, `kernel.advance`) or "numpy" (the reference,
            `advance_numpy`); None reads `$HAPTIC_CLICK_KERNEL` (default "numba").
    """

    ROW_STATE = ("p", "sub", "table_start", "table_w", "state", "slipping", "_P")
    """Attributes holding per-episode arrays (episodes on axis 0), for `BatchSim.reset_rows`."""

    def __init__(
        self, spec: KnobSpec, params: list[dict[str, float]] | dict[str, np.ndarray], kernel: str | None = None
    ):
        self.spec = spec
        self.kernel = resolve_kernel(kernel)
        self.p = stack_params(params)
        # the detent table on its window of the grid: start index [B], values [B, W] (zero outside)
        self.table_start, self.table_w = detent_windows(spec, self.p)
        b = len(self.table_start)
        self.rows = np.arange(b)
        self.state = np.zeros((b, len(STATE_KEYS)))  # th, om, thg, omg, delta, ring, ring_v, tc
        self.slipping = np.zeros(b, dtype=bool)
        self.sub = substep_params(self.p)
        self._P = np.stack([self.sub[k] for k in SUBSTEP_KEYS], axis=1)  # [B, 12] for the kernel

    def detent(self, th: np.ndarray) -> np.ndarray:
        """[B] detent torque at knob angles `th`, by linear interpolation of the table."""
        x = np.clip((th - _GRID[0]) / (GRID_DEG * DEG), 0.0, len(_GRID) - 1.001)
        i = x.astype(np.int64)
        f = x - i
        t0 = window_value(self.table_start, self.table_w, self.rows, i)
        return t0 + f * (window_value(self.table_start, self.table_w, self.rows, i + 1) - t0)

    @property
    def table(self) -> np.ndarray:
        """[B, G] the full detent tables (zero outside the windows `table_start`, `table_w`)."""
        table = np.zeros((len(self.table_start), len(_GRID)))
        w = self.table_w.shape[1]
        np.put_along_axis(table, self.table_start[:, None] + np.arange(w), self.table_w, axis=1)
        return table

    th = _state_row(0, "[B] knob travel angle (rad).")
    om = _state_row(1, "[B] knob angular velocity (rad/s).")
    thg = _state_row(2, "[B] wrist angle (rad of travel).")
    omg = _state_row(3, "[B] wrist angular velocity (rad/s).")
    delta = _state_row(4, "[B] slip offset between pads and knob (rad).")
    ring = _state_row(5, "[B] torque felt at the fingertips (N·m; rings).")
    ring_v = _state_row(6, "[B] its rate (N·m/s).")
    tc = _state_row(7, "[B] contact torque at the last substep (N·m).")

    def advance(self, rotate: np.ndarray, active: np.ndarray):
        """Run one control period (50 substeps) with the selected kernel.

        Args:
            rotate: [B] bool, the wrist turns during this period.
            active: [B] bool, episodes still running; the wrist of the others
                stays put (their state is no longer read).

        Returns:
            dict of per-substep histories [50, B] (th, thg, ring, omg) and per-period
            summaries [B] (wall_max, th_max, slipped).
        """
        cmd = np.where(rotate & active, self.p["speed"], 0.0)
        if self.kernel == "numpy":
            return self.advance_numpy(cmd)
        b = len(cmd)
        o = {
            "hist": np.empty((b, 4, SUBSTEPS)),
            "wall_max": np.empty(b),
            "th_max": np.empty(b),
            "slipped": np.empty(b, dtype=bool),
        }
        kernel.advance(
            self._P,
            self.table_start,
            self.table_w,
            np.array([_GRID[0], GRID_DEG * DEG, len(_GRID) - 1.001, DT, DT / 0.03]),
            self.state,
            self.slipping,
            cmd,
            o["hist"],
            o["wall_max"],
            o["th_max"],
            o["slipped"],
        )
        h = o["hist"]
        return {
            "th": h[:, 0].T,
            "thg": h[:, 1].T,
            "ring": h[:, 2].T,
            "omg": h[:, 3].T,
            "wall_max": o["wall_max"],
            "th_max": o["th_max"],
            "slipped": o["slipped"],
        }

    def advance_numpy(self, cmd: np.ndarray):
        """The numpy reference of `advance`, given the commanded wrist speeds cmd [B] (rad/s)."""
        p = self.sub
        hist = np.empty((4, SUBSTEPS, len(cmd)))
        wall_max = np.zeros(len(cmd))
        th_max = self.th.copy()
        slipped = np.zeros(len(cmd), dtype=bool)
        inv_j, w2, zw = p["inv_j"], p["w2"], p["zw"]
        for k in range(SUBSTEPS):
            self.omg += (cmd - self.omg) * (DT / 0.03)  # wrist velocity loop, 30 ms
            self.thg += self.omg * DT
            twist = self.thg - self.th - self.delta
            tc = p["k_s"] * twist
            limit = np.where(self.slipping, p["slip_kinetic"], p["slip_limit"])
            over = np.abs(tc) > limit
            self.slipping = over
            tc = np.where(over, np.sign(twist) * p["slip_kinetic"], tc)
            self.delta = np.where(over, self.thg - self.th - tc / p["k_s"], self.delta)
            slipped |= over
            pen = np.maximum(self.th - p["wall"], 0.0) + np.minimum(self.th - p["wall_lo"], 0.0)
            tw = np.where(pen != 0.0, p["k_w"] * pen + p["b_w"] * self.om, 0.0)
            fr = p["friction"] * self.om / np.sqrt(self.om * self.om + 4e-4)
            acc = (tc - self.detent(self.th) - tw - fr - p["damping"] * self.om) * inv_j
            self.om = self.om + acc * DT
            self.th = self.th + self.om * DT
            self.ring_v += (w2 * (tc - self.ring) - zw * self.ring_v) * DT
            self.ring += self.ring_v * DT
            np.maximum(wall_max, np.abs(tw), out=wall_max)
            np.maximum(th_max, self.th, out=th_max)
            hist[0, k], hist[1, k], hist[2, k], hist[3, k] = self.th, self.thg, self.ring, self.omg
        self.tc = tc
        return {
            "th": hist[0],
            "thg": hist[1],
            "ring": hist[2],
            "omg": hist[3],
            "wall_max": wall_max,
            "th_max": th_max,
            "slipped": slipped,
        }
