"""`BatchSim`: B episodes of one knob stepped together, with expert labels.

An episode: at reset the gripper has grasped the knob and holds it for a
calibration window (`calib_steps` frames, which fix the normalisation), then
the controller picks a phase every 50 ms: 0 hold, 1 rotate, 2 stop. The plan
only moves forward (the executed phase is the maximum of all phases asked so
far). The episode terminates `settle_steps` after the stop, or at once on a
slip or when the mechanism nearly breaks; it is truncated at `max_steps`.

Expert labels (the reward): +1 at the frames where the task has succeeded
(stopped, the click completed, the knob in its stoppable window), -1 from the
first failure on and at stopped frames outside the window (0 while a stopped
knob still moves on toward the window), 0 otherwise.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import kernel
from .fingertip import GEO_F, GEO_I, N_TAXELS
from .draws import draw_batch
from .kernel import FLAG_KEYS, INT_KEYS, TIME_KEYS, resolve_kernel
from .knobs import KnobSpec, get_knob
from .physics import (
    CONTROL_DT,
    DEG,
    DT,
    FAILURES,
    GRID_DEG,
    SLIP_FAIL_DEG,
    SUBSTEPS,
    TOUCH_NM,
    KnobDynamics,
    _GRID,
    draw_knob_params,
    widen,
)
from .sensor import _FSAT, COUNTS_MAX, Normaliser, SensorChain, draw_sensor_params
from .tactile import Tactile, draw_grasp_params

SENSOR_HZ = 35.0
NOISE_AHEAD = 16  # reads of noise drawn at once from an episode's own generator
_CODE = {name: i + 1 for i, name in enumerate(FAILURES)}
TRUTH_STEP_KEYS = ("knob_angle", "gripper_angle", "contact_torque", "click", "slip", "wall")


def draw_episode(spec: KnobSpec, rng: np.random.Generator) -> tuple[dict, dict, dict]:
    """An episode's knob, grasp and sensor parameters, drawn in this order from its generator.

    `draws.draw_batch(draw_episode, spec, rngs)` gives them for B generators at once.
    """
    return draw_knob_params(spec, rng), draw_grasp_params(spec, rng), draw_sensor_params(rng)


def _validate_actions(actions, n: int, check_range: bool = True) -> np.ndarray:
    """[n] int64 actions, or a one-line ValueError; `check_range=False` leaves the range to the kernel."""
    a = np.asarray(actions)
    if a.shape != (n,):
        raise ValueError(f"actions must have shape ({n},), got {a.shape}")
    if a.dtype.kind not in "iu":
        if not (a.dtype.kind == "f" and np.all(a == np.round(a))):
            raise ValueError(f"actions must be integers 0 (hold), 1 (rotate) or 2 (stop), got {a!r}")
    if check_range and np.any((a < 0) | (a > 2)):
        _bad_actions(a)
    return a.astype(np.int64, copy=False)


def _bad_actions(a: np.ndarray):
    raise ValueError(f"actions must be 0 (hold), 1 (rotate) or 2 (stop), got {a!r}")


def _column(table: str, i: int, doc: str) -> property:
    """An attribute that is column `i` of the [B, k] array `table` (both kernels keep the episode state there)."""

    def get(self) -> np.ndarray:
        return getattr(self, table)[:, i]

    def set(self, value) -> None:
        getattr(self, table)[:, i] = value

    return property(get, set, doc=doc)


class BatchSim:
    """B simulated grasp-and-turn episodes of one knob.

    Args:
        knob: knob name or `KnobSpec`.
        seeds: one seed (int or `numpy.random.SeedSequence`) per episode; each
            episode draws everything from its own generator.
        max_steps: truncation (control steps after reset).
        settle_steps: control steps between the stop and the end of the episode.
        calib_steps: frames of the stationary hold that fix the normalisation.
        kernel: "numba" (the compiled core, `kernel.py`) or "numpy" (the
            reference); None reads `$HAPTIC_CLICK_KERNEL` (default "numba").
            Both give the same episodes.
    """

    def __init__(
        self,
        knob: str | KnobSpec,
        seeds: Sequence,
        max_steps: int = 160,
        settle_steps: int = 6,
        calib_steps: int = 10,
        kernel: str | None = None,
    ):
        self.spec = get_knob(knob)
        self.kernel = resolve_kernel(kernel)
        if len(seeds) == 0:
            raise ValueError("BatchSim needs at least one seed")
        self.seeds = list(seeds)
        self.n = len(self.seeds)
        self.max_steps, self.settle_steps, self.calib_steps = max_steps, settle_steps, calib_steps
        self.rows = np.arange(self.n)
        self.t = -1

    # the per-episode state: columns of three tables (`kernel.FLAG_KEYS`, `INT_KEYS`, `TIME_KEYS`)
    done = _column("_flags", kernel.DONE, "[B] bool, the episode has ended (terminated or truncated).")
    clicked = _column("_flags", kernel.CLICKED, "[B] bool, the click has happened.")
    success = _column("_flags", kernel.SUCCESS, "[B] bool, the episode ended in success.")
    terminated = _column("_flags", kernel.TERMINATED, "[B] bool, the episode terminated.")
    truncated = _column("_flags", kernel.TRUNCATED, "[B] bool, the episode was truncated.")
    phase = _column("_ints", kernel.PHASE, "[B] the executed phase (0 hold, 1 rotate, 2 stop).")
    step_index = _column("_ints", kernel.STEP_INDEX, "[B] control periods simulated (the sensor clock).")
    ep_t = _column("_ints", kernel.EP_T, "[B] control steps since the episode's reset.")
    click_step = _column("_ints", kernel.CLICK_STEP, "[B] step of the click (-1: none yet).")
    stop_step = _column("_ints", kernel.STOP_STEP, "[B] first step of the stop phase (-1: none yet).")
    stop_count = _column("_ints", kernel.STOP_COUNT, "[B] steps spent stopped.")
    code = _column("_ints", kernel.CODE, "[B] failure code (0 none, else 1 + index in `FAILURES`).")
    phase_t0 = _column("_times", kernel.PHASE_T0, "[B] the sensor's first sample time (s).")
    last_sample = _column("_times", kernel.LAST_SAMPLE, "[B] time of the latest sensor read (s).")

    # ------------------------------------------------------------------ reset
    ROW_STATE = ("_flags", "_ints", "_times", "obs", "raw", "truth", "_shared", "_noise", "_noise_at")
    """Attributes holding per-episode arrays (episodes on axis 0), for `reset_rows`."""

    def reset(self) -> np.ndarray:
        """Grasp, hold for the calibration window, and return o_0 [B, 44] float32."""
        n = self.n
        self.rngs = [np.random.default_rng(s) for s in self.seeds]
        # a generator handed in is shared with the caller: draw its noise read by read (only
        # for running episodes); one made here from a seed draws NOISE_AHEAD reads at once
        self._shared = np.array([isinstance(s, np.random.Generator) for s in self.seeds])
        self._noise = np.zeros((n, NOISE_AHEAD, 2, N_TAXELS))
        self._noise_at = np.full(n, NOISE_AHEAD)
        self._flags = np.zeros((n, len(FLAG_KEYS)), dtype=bool)
        self._ints = np.zeros((n, len(INT_KEYS)), dtype=np.int64)
        self._times = np.zeros((n, len(TIME_KEYS)))
        self._index_generators()
        knob, grasp, self.sp = draw_batch(draw_episode, self.spec, self.rngs)
        self.dyn = KnobDynamics(self.spec, knob, self.kernel)
        self.kp = self.dyn.p
        self.tactile = Tactile(self.spec, grasp, self.kp)
        f0 = self.tactile.forces(self.dyn.thg, self.dyn.ring)
        self.sensor = SensorChain(self.sp, f0)
        self.phase_t0 = self.sp["phase"][:, 0]
        self.last_sample = self.phase_t0
        for key in TIME_KEYS[2:]:
            self._times[:, TIME_KEYS.index(key)] = self.kp[key]
        grasp_raw = self._read(f0, first=True)
        hold = [self._read(f0) for _ in range(self.calib_steps)]
        self.normalise = Normaliser(grasp_raw, np.stack(hold, axis=1))
        self.obs = self.normalise(hold[-1])
        self.raw = hold[-1]
        self.t = 0  # control steps since reset(); ep_t counts per episode (`reset_rows` restarts it)
        self.click_step = -1
        self.stop_step = -1
        self.truth = self._truth(np.ones(n, bool), np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool))
        self._prepare_kernel()
        return self.obs.copy()

    def _prepare_kernel(self) -> None:
        """The compiled step's scratch arrays and constants (after `reset`, `reset_rows`)."""
        n = self.n
        self._W = np.zeros((n, kernel.N_SCRATCH))
        self._E = np.zeros(n)
        self._zargs = np.zeros((n, 2, kernel.N_ZARGS))
        self._contact = np.zeros((n, 2, 3))
        radius_m = self.spec.diameter_mm / 2000.0
        self._K = np.array(
            [_GRID[0], GRID_DEG * DEG, len(_GRID) - 1.001, DT, DT / 0.03, radius_m, CONTROL_DT, SENSOR_HZ, *GEO_F[:3]]
        )
        self._K2 = np.array(
            [
                TOUCH_NM,
                SLIP_FAIL_DEG * DEG,
                0.1 * DEG,
                COUNTS_MAX,
                self.settle_steps,
                self.max_steps,
                float(self.spec.mechanism == "switch"),
                float(self.spec.shape == "bar"),
            ]
        )

    def _read(self, forces: np.ndarray, first: bool = False) -> np.ndarray:
        """Read the arrays at the latest 35 Hz sample of the current control period."""
        end = (self.step_index + 1) * CONTROL_DT
        k = np.floor((end - self.phase_t0) * SENSOR_HZ)
        sample = self.phase_t0 + k / SENSOR_HZ
        dt = np.maximum(sample - self.last_sample, 0.0) if not first else np.zeros(self.n)
        self.last_sample = sample
        self.step_index += 0 if first else 1
        self._draw_noise(self._private, self._shared_rows)
        draws = self._noise[self.rows, np.minimum(self._noise_at, NOISE_AHEAD - 1)]
        self._noise_at += 1
        return self.sensor.read(forces, dt[:, None], draws[:, 0], draws[:, 1])

    def _draw_noise(self, private: np.ndarray, shared: list[int]) -> None:
        """Draw this read's white noise and random walk, [2, 44] per running episode, into the buffer.

        The read's draws are `_noise[b, min(_noise_at[b], NOISE_AHEAD - 1)]`. An
        episode with a private generator draws `NOISE_AHEAD` reads at once when its
        buffer is used up, one with a shared generator this read only; an
        episode's draws follow one another in its stream either way. Finished
        episodes draw nothing.

        Args:
            private: indices of the episodes with private generators.
            shared: per episode with a shared generator: its index, its generator's
                `standard_normal` and the buffer's read `_noise[b, NOISE_AHEAD - 1]` (the
                read of such an episode: its `_noise_at` starts at `NOISE_AHEAD`).
        """
        if len(private):
            at, done = self._noise_at[private], self.done[private]
            empty = private[(at == NOISE_AHEAD) & ~done]
            for b in empty:
                self.rngs[b].standard_normal((NOISE_AHEAD, 2, N_TAXELS), out=self._noise[b])
            self._noise_at[empty] = 0
        done = self._flags[:, kernel.DONE]
        for b, draw, out in shared:  # the generator's standard_normal, the buffer's last read
            if not done[b]:
                draw(out=out)

    def reset_rows(self, rows, seeds: Sequence) -> np.ndarray:
        """Start new episodes in `rows` from `seeds`; the other episodes carry on.

        Each new episode is exactly the one a fresh `BatchSim` of its seed runs.

        Args:
            rows: [R] distinct episode indices.
            seeds: R seeds (as in the constructor).

        Returns:
            o_0 [R, 44] float32 of the new episodes.
        """
        rows = np.asarray(rows, dtype=np.int64)
        if self.t < 0:
            raise RuntimeError("call reset() before reset_rows()")
        if (
            rows.ndim != 1
            or len(rows) != len(seeds)
            or len(np.unique(rows)) != len(rows)
            or (len(rows) and (rows.min() < 0 or rows.max() >= self.n))
        ):
            raise ValueError(f"rows must be distinct indices in [0, {self.n}), one per seed; got {rows!r}")
        if len(rows) == 0:
            return np.zeros((0, N_TAXELS), np.float32)
        sub = BatchSim(self.spec, seeds, self.max_steps, self.settle_steps, self.calib_steps, self.kernel)
        obs = sub.reset()
        width = max(self.dyn.table_w.shape[1], sub.dyn.table_w.shape[1])  # detent windows of one width
        self.dyn.table_w, sub.dyn.table_w = widen(self.dyn.table_w, width), widen(sub.dyn.table_w, width)
        for mine, theirs in (
            (self, sub),
            (self.dyn, sub.dyn),
            (self.tactile, sub.tactile),
            (self.sensor, sub.sensor),
            (self.normalise, sub.normalise),
        ):
            for name in type(mine).ROW_STATE:
                a, b = getattr(mine, name), getattr(theirs, name)
                for key in a if isinstance(a, dict) else [None]:
                    (a if key is None else a[key])[rows] = b if key is None else b[key]
        for i, b in enumerate(rows):
            self.seeds[b], self.rngs[b] = seeds[i], sub.rngs[i]
        self._index_generators()
        return obs

    def _index_generators(self) -> None:
        self._shared_rows = [
            (b, self.rngs[b].standard_normal, self._noise[b, NOISE_AHEAD - 1]) for b in np.flatnonzero(self._shared)
        ]  # episodes drawing read by read
        self._private = np.flatnonzero(~self._shared)

    def _sample_substep(self) -> np.ndarray:
        """[B] index of the substep of the latest sensor sample in this period."""
        start = self.step_index * CONTROL_DT
        k = np.floor((start + CONTROL_DT - self.phase_t0) * SENSOR_HZ)
        sample = self.phase_t0 + k / SENSOR_HZ
        return np.clip(np.rint((sample - start) / DT).astype(np.int64) - 1, 0, SUBSTEPS - 1)

    def _truth(self, live, click, slip, wall) -> dict[str, np.ndarray]:
        """The step's ground truth; a finished episode keeps its last angles and torque."""
        d = self.dyn
        new = {"knob_angle": d.th, "gripper_angle": d.thg, "contact_torque": d.tc}
        if self.t > 0:
            new = {k: np.where(live, v, self.truth[k]) for k, v in new.items()}
        return {**{k: v.astype(np.float32) for k, v in new.items()}, "click": click, "slip": slip, "wall": wall}

    # ------------------------------------------------------------------- step
    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Execute one phase per episode for 50 ms and read the next frame.

        Args:
            actions: [B] ints in {0, 1, 2}; ignored for finished episodes.

        Returns:
            obs [B, 44] float32, reward [B] int8, terminated [B] bool, truncated [B] bool.
            Finished episodes repeat their last frame with reward 0.
        """
        if self.t < 0:
            raise RuntimeError("call reset() before step()")
        if self.kernel == "numba":
            return self._step_compiled(_validate_actions(actions, self.n, check_range=False))
        a = _validate_actions(actions, self.n)
        live = ~self.done
        self.phase = np.where(live, np.maximum(self.phase, a), self.phase)
        idx = self._sample_substep()
        th_start = self.dyn.th.copy()
        out = self.dyn.advance(self.phase == 1, live)
        self._period = {k: out[k] for k in ("th_max", "wall_max", "slipped")}
        at = (idx, self.rows)
        forces = self.tactile.forces(
            out["thg"][at],
            out["ring"][at],
            out["omg"][at] / self.kp["speed"],
            self.step_index * CONTROL_DT + (idx + 1) * DT,
        )
        raw = self._read(forces)
        obs = self.normalise(raw)
        self.t += 1
        self.ep_t += 1
        kp = self.kp
        click_now = live & ~self.clicked & (out["th_max"] >= kp["click_angle"])
        self.click_step = np.where(click_now, self.ep_t, self.click_step)
        self.clicked |= click_now
        wall = out["wall_max"] > TOUCH_NM
        events = np.zeros(self.n, dtype=np.int64)
        for name, hit in (
            ("second_click", self._second_click(out["th_max"])),
            ("excessive_rotation", wall),
            ("wall_push", out["wall_max"] > 0.4 * kp["break"]),
            ("near_breaking", out["wall_max"] > kp["break"]),
            ("slip", np.abs(self.dyn.delta) > SLIP_FAIL_DEG * DEG),
        ):
            events = np.where(hit, _CODE[name], events)  # later entries are more severe
        worse = live & (events > 0) & ((self.code == 0) | (events < self.code))
        self.code = np.where(worse, events, self.code)
        stopped = self.phase == 2
        self.stop_step = np.where(live & stopped & (self.stop_step < 0), self.ep_t, self.stop_step)
        self.stop_count += live & stopped
        if self.spec.mechanism == "switch":  # clicked and not pushing on the far wall
            in_window = self.clicked & (out["wall_max"] <= TOUCH_NM)
        else:  # clicked and inside the target well's capture
            in_window = self.clicked & ~wall & (self.dyn.th > kp["window_lo"] - 1e-9) & (self.dyn.th < kp["window_hi"])
        failed = self.code > 0
        terminal = live & (
            (self.code == _CODE["slip"])
            | (self.code == _CODE["near_breaking"])
            | (self.stop_count >= self.settle_steps)
        )
        # stopped outside the window: -1, except while the knob is still moving on toward the
        # window (it advanced > 0.1 deg in this period: the click may still complete)
        advancing = (self.dyn.th - th_start > 0.1 * DEG) & ~terminal
        reward = np.where(failed, -1, np.where(stopped, np.where(in_window, 1, np.where(advancing, 0, -1)), 0))
        trunc = live & ~terminal & (self.ep_t >= self.max_steps)
        self._judge(terminal & ~failed, in_window)
        self.code = np.where(trunc & (self.code == 0), _CODE["timeout"], self.code)
        self.terminated |= terminal
        self.truncated |= trunc
        self.obs = np.where(live[:, None], obs, self.obs)
        self.raw = np.where(live[:, None], raw, self.raw)
        self.truth = self._truth(live, click_now, out["slipped"] & live, wall & live)
        self.done |= terminal | trunc
        return self.obs.copy(), np.where(live, reward, 0).astype(np.int8), terminal, trunc

    def _step_compiled(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`step` with the compiled kernels: two calls, numpy's tanh and exp between them."""
        d, tac, sen = self.dyn, self.tactile, self.sensor
        bad = kernel.step_physics(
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
            SUBSTEPS,
            self._W,
            self._E,
            self._zargs,
            self._contact,
        )
        if bad >= 0:
            _bad_actions(a)
        self._draw_noise(self._private, self._shared_rows)
        if self.spec.shape != "bar":  # a bar's forces do not depend on the blur across the pad
            np.tanh(self._zargs, out=self._zargs)
        np.exp(self._E, out=self._E)
        n = self.n
        truth_f, truth_b, out = np.empty((3, n), np.float32), np.empty((3, n), bool), np.empty((3, n), np.int8)
        kernel.step_sense(
            self._flags,
            self._ints,
            self._times,
            d.state,
            tac.G,
            tac.wx,
            sen.S,
            sen.Q,
            _FSAT,
            self._noise,
            self._noise_at,
            self.normalise.offset,
            self.normalise.scale,
            self._W,
            self._E,
            self._zargs,
            self._contact,
            self.obs,
            self.raw,
            truth_f,
            truth_b,
            out,
            self._K2,
            GEO_F,
            GEO_I,
        )
        self.t += 1
        self.truth = dict(zip(TRUTH_STEP_KEYS, (*truth_f, *truth_b)))
        return self.obs.copy(), out[0], out[1].view(bool), out[2].view(bool)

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

    def _second_click(self, th_max: np.ndarray) -> np.ndarray:
        if self.spec.mechanism != "wells":
            return np.zeros(self.n, dtype=bool)
        return th_max >= self.kp["window_hi"]

    def _judge(self, ending: np.ndarray, in_window: np.ndarray) -> None:
        """Success or the end-state failure of episodes that stopped cleanly."""
        ok = ending & in_window
        self.success |= ok
        bad = ending & ~in_window
        if self.spec.mechanism == "wells":
            short = self.dyn.th < self.kp["click_angle"]
            self.code = np.where(bad & short, _CODE["insufficient_rotation"], self.code)
            self.code = np.where(bad & ~short, _CODE["stuck"], self.code)
        else:
            self.code = np.where(bad, _CODE["insufficient_rotation"], self.code)

    @property
    def failure(self) -> list[str | None]:
        """Per episode: the failure reason, or None (success, or still running)."""
        return [None if c == 0 else FAILURES[c - 1] for c in self.code]

    def click_time(self) -> np.ndarray:
        """[B] seconds from reset to the step of the click (NaN if none)."""
        return np.where(self.click_step >= 0, self.click_step * CONTROL_DT, np.nan)
