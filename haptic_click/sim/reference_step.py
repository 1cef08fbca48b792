"""The numpy reference of `BatchSim.step` (a mixin): what the compiled step repeats operation for operation."""

from __future__ import annotations

import numpy as np

from .columns import TRUTH_STEP_KEYS  # noqa: F401  (re-exported)
from .physics import CONTROL_DT, DEG, DT, FAILURES, SLIP_FAIL_DEG, SUBSTEPS, TOUCH_NM

SENSOR_HZ = 35.0  # the arrays' read rate
_CODE = {name: i + 1 for i, name in enumerate(FAILURES)}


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


class ReferenceStep:
    """`BatchSim`'s step in numpy (`kernel="numpy"`), the labels and the ground truth of a step."""

    def _step_reference(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`BatchSim.step` for validated actions a [B] int64."""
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
