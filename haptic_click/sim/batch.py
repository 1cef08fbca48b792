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

from .fingertip import N_TAXELS
from .kernel import resolve_kernel
from .knobs import KnobSpec, get_knob
from .physics import (CONTROL_DT, DEG, DT, FAILURES, SLIP_FAIL_DEG, SUBSTEPS, TOUCH_NM,
                      KnobDynamics, draw_knob_params)
from .sensor import Normaliser, SensorChain, draw_sensor_params
from .tactile import Tactile, draw_grasp_params

SENSOR_HZ = 35.0
NOISE_AHEAD = 16  # reads of noise drawn at once from an episode's own generator
_CODE = {name: i + 1 for i, name in enumerate(FAILURES)}
TRUTH_STEP_KEYS = ("knob_angle", "gripper_angle", "contact_torque", "click", "slip", "wall")


def _validate_actions(actions, n: int) -> np.ndarray:
    a = np.asarray(actions)
    if a.shape != (n,):
        raise ValueError(f"actions must have shape ({n},), got {a.shape}")
    if not np.issubdtype(a.dtype, np.integer):
        if not (np.issubdtype(a.dtype, np.floating) and np.all(a == np.round(a))):
            raise ValueError(f"actions must be integers 0 (hold), 1 (rotate) or 2 (stop), got {a!r}")
    if np.any((a < 0) | (a > 2)):
        raise ValueError(f"actions must be 0 (hold), 1 (rotate) or 2 (stop), got {a!r}")
    return a.astype(np.int64)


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

    def __init__(self, knob: str | KnobSpec, seeds: Sequence, max_steps: int = 160,
                 settle_steps: int = 6, calib_steps: int = 10, kernel: str | None = None):
        self.spec = get_knob(knob)
        self.kernel = resolve_kernel(kernel)
        if len(seeds) == 0:
            raise ValueError("BatchSim needs at least one seed")
        self.seeds = list(seeds)
        self.n = len(self.seeds)
        self.max_steps, self.settle_steps, self.calib_steps = max_steps, settle_steps, calib_steps
        self.rows = np.arange(self.n)
        self.t = -1

    # ------------------------------------------------------------------ reset
    ROW_STATE = ("phase_t0", "last_sample", "step_index", "ep_t", "obs", "raw", "phase", "done", "terminated",
                 "truncated", "clicked", "click_step", "stop_step", "stop_count", "code", "success", "truth",
                 "_shared", "_noise", "_noise_at")
    """Attributes holding per-episode arrays (episodes on axis 0), for `reset_rows`."""

    def reset(self) -> np.ndarray:
        """Grasp, hold for the calibration window, and return o_0 [B, 44] float32."""
        self.rngs = [np.random.default_rng(s) for s in self.seeds]
        # a generator handed in is shared with the caller: draw its noise read by read (only
        # for running episodes); one made here from a seed draws NOISE_AHEAD reads at once
        self._shared = np.array([isinstance(s, np.random.Generator) for s in self.seeds])
        self._noise = np.zeros((self.n, NOISE_AHEAD, 2, N_TAXELS))
        self._noise_at = np.full(self.n, NOISE_AHEAD)
        knob = [draw_knob_params(self.spec, r) for r in self.rngs]
        grasp = [draw_grasp_params(self.spec, r) for r in self.rngs]
        sens = [draw_sensor_params(r) for r in self.rngs]
        self.dyn = KnobDynamics(self.spec, knob, self.kernel)
        self.kp = self.dyn.p
        self.tactile = Tactile(self.spec, grasp, self.kp, self.kernel)
        self.sp = {k: np.stack([s[k] for s in sens]) for k in sens[0]}
        f0 = self.tactile.forces(self.dyn.thg, self.dyn.ring)
        self.sensor = SensorChain(self.sp, f0, self.kernel)
        self.phase_t0 = self.sp["phase"][:, 0]
        self.last_sample = self.phase_t0.copy()
        self.step_index = np.zeros(self.n, dtype=np.int64)
        self.done = np.zeros(self.n, dtype=bool)
        grasp_raw = self._read(f0, first=True)
        hold = [self._read(f0) for _ in range(self.calib_steps)]
        self.normalise = Normaliser(grasp_raw, np.stack(hold, axis=1))
        self.obs = self.normalise(hold[-1])
        self.raw = hold[-1]
        n = self.n
        self.t = 0  # control steps since reset()
        self.ep_t = np.zeros(n, dtype=np.int64)  # per episode (equal to t unless `reset_rows` restarted it)
        self.phase = np.zeros(n, dtype=np.int64)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.clicked = np.zeros(n, dtype=bool)
        self.click_step = np.full(n, -1, dtype=np.int64)
        self.stop_step = np.full(n, -1, dtype=np.int64)
        self.stop_count = np.zeros(n, dtype=np.int64)
        self.code = np.zeros(n, dtype=np.int64)
        self.success = np.zeros(n, dtype=bool)
        self.truth = self._truth(np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool))
        return self.obs.copy()

    def _read(self, forces: np.ndarray, first: bool = False) -> np.ndarray:
        """Read the arrays at the latest 35 Hz sample of the current control period."""
        end = (self.step_index + 1) * CONTROL_DT
        k = np.floor((end - self.phase_t0) * SENSOR_HZ)
        sample = self.phase_t0 + k / SENSOR_HZ
        dt = np.maximum(sample - self.last_sample, 0.0) if not first else np.zeros(self.n)
        self.last_sample = sample
        self.step_index += 0 if first else 1
        draws = self._draw_noise()
        return self.sensor.read(forces, dt[:, None], draws[:, 0], draws[:, 1])

    def _draw_noise(self) -> np.ndarray:
        """[B, 2, 44] standard normal draws of this read (white noise, random walk).

        An episode's draws follow one another in its stream whether they are
        drawn one read at a time or `NOISE_AHEAD` reads at once.
        """
        empty = np.flatnonzero((self._noise_at == NOISE_AHEAD) & ~self._shared)
        for b in empty:
            self.rngs[b].standard_normal((NOISE_AHEAD, 2, N_TAXELS), out=self._noise[b])
        self._noise_at[empty] = 0
        draws = self._noise[self.rows, np.minimum(self._noise_at, NOISE_AHEAD - 1)]
        self._noise_at += 1
        for b in np.flatnonzero(self._shared & ~self.done):
            self.rngs[b].standard_normal((2, N_TAXELS), out=draws[b])
        return draws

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
        if rows.ndim != 1 or len(rows) != len(seeds) or len(np.unique(rows)) != len(rows) or (
                len(rows) and (rows.min() < 0 or rows.max() >= self.n)):
            raise ValueError(f"rows must be distinct indices in [0, {self.n}), one per seed; got {rows!r}")
        if len(rows) == 0:
            return np.zeros((0, N_TAXELS), np.float32)
        sub = BatchSim(self.spec, seeds, self.max_steps, self.settle_steps, self.calib_steps, self.kernel)
        obs = sub.reset()
        for mine, theirs in ((self, sub), (self.dyn, sub.dyn), (self.tactile, sub.tactile),
                             (self.sensor, sub.sensor), (self.normalise, sub.normalise)):
            for name in type(mine).ROW_STATE:
                a, b = getattr(mine, name), getattr(theirs, name)
                for key in (a if isinstance(a, dict) else [None]):
                    (a if key is None else a[key])[rows] = b if key is None else b[key]
        for i, b in enumerate(rows):
            self.seeds[b], self.rngs[b] = seeds[i], sub.rngs[i]
        return obs

    def _sample_substep(self) -> np.ndarray:
        """[B] index of the substep of the latest sensor sample in this period."""
        start = self.step_index * CONTROL_DT
        k = np.floor((start + CONTROL_DT - self.phase_t0) * SENSOR_HZ)
        sample = self.phase_t0 + k / SENSOR_HZ
        return np.clip(np.rint((sample - start) / DT).astype(np.int64) - 1, 0, SUBSTEPS - 1)

    def _truth(self, click, slip, wall) -> dict[str, np.ndarray]:
        d = self.dyn
        return {"knob_angle": d.th.astype(np.float32), "gripper_angle": d.thg.astype(np.float32),
                "contact_torque": d.tc.astype(np.float32) if np.ndim(d.tc) else np.zeros(self.n, np.float32),
                "click": click, "slip": slip, "wall": wall}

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
        a = _validate_actions(actions, self.n)
        live = ~self.done
        self.phase = np.where(live, np.maximum(self.phase, a), self.phase)
        idx = self._sample_substep()
        th_start = self.dyn.th.copy()
        out = self.dyn.advance(self.phase == 1, live)
        at = (idx, self.rows)
        forces = self.tactile.forces(out["thg"][at], out["ring"][at], out["omg"][at] / self.kp["speed"],
                                     self.step_index * CONTROL_DT + (idx + 1) * DT)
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
        for name, hit in (("second_click", self._second_click(out["th_max"])),
                          ("excessive_rotation", wall),
                          ("wall_push", out["wall_max"] > 0.4 * kp["break"]),
                          ("near_breaking", out["wall_max"] > kp["break"]),
                          ("slip", np.abs(self.dyn.delta) > SLIP_FAIL_DEG * DEG)):
            events = np.where(hit, _CODE[name], events)  # later entries are more severe
        worse = live & (events > 0) & ((self.code == 0) | (events < self.code))
        self.code = np.where(worse, events, self.code)
        stopped = self.phase == 2
        self.stop_step = np.where(live & stopped & (self.stop_step < 0), self.ep_t, self.stop_step)
        self.stop_count += live & stopped
        if self.spec.mechanism == "switch":  # clicked and not pushing on the far wall
            in_window = self.clicked & (out["wall_max"] <= TOUCH_NM)
        else:  # clicked and inside the target well's capture
            in_window = self.clicked & ~wall & (self.dyn.th > kp["window_lo"] - 1e-9) & (
                self.dyn.th < kp["window_hi"])
        failed = self.code > 0
        terminal = live & ((self.code == _CODE["slip"]) | (self.code == _CODE["near_breaking"])
                           | (self.stop_count >= self.settle_steps))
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
        self.truth = self._truth(click_now, out["slipped"] & live, wall & live)
        self.done |= terminal | trunc
        return self.obs.copy(), np.where(live, reward, 0).astype(np.int8), terminal, trunc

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
