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
from .fingertip import N_TAXELS
from .compiled_step import SENSOR_HZ, CompiledStep
from .draws import draw_batch, draw_count
from .pcg64 import set_pcg_state
from .kernel import FLAG_KEYS, INT_KEYS, TIME_KEYS, resolve_kernel
from .knobs import KnobSpec, get_knob
from .physics import CONTROL_DT, FAILURES, KnobDynamics, draw_knob_params, widen
from .sensor import Normaliser, SensorChain, draw_sensor_params
from .tactile import Tactile, draw_grasp_params
from .reference_step import TRUTH_STEP_KEYS, ReferenceStep, _bad_actions, _validate_actions  # noqa: F401

NOISE_AHEAD = 16  # reads of noise the numpy reference draws at once from an episode's own generator


def draw_episode(spec: KnobSpec, rng: np.random.Generator) -> tuple[dict, dict, dict]:
    """An episode's knob, grasp and sensor parameters, drawn in this order from its generator.

    `draws.draw_batch(draw_episode, spec, rngs)` gives them for B generators at once.
    """
    return draw_knob_params(spec, rng), draw_grasp_params(spec, rng), draw_sensor_params(rng)


def _column(table: str, i: int, doc: str) -> property:
    """An attribute that is column `i` of the [B, k] array `table` (both kernels keep the episode state there)."""

    def get(self) -> np.ndarray:
        return getattr(self, table)[:, i]

    def set(self, value) -> None:
        getattr(self, table)[:, i] = value

    return property(get, set, doc=doc)


class BatchSim(ReferenceStep, CompiledStep):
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
        draw_ahead: generators handed in as seeds are lent, not shared: they are put back to
            just after their episode's last read when the episode ends (and by
            `sync_generators`), not after every step; for a caller that draws nothing from
            them while their episodes run, the streams are the same. (The compiled kernel
            draws a PCG64 generator's noise from its state, `CompiledStep._prepare_draws`;
            the numpy reference draws `NOISE_AHEAD` reads at once from private and lent ones.)
        reuse_arrays: the compiled step writes each step's labels and truth (`step`'s reward,
            terminated and truncated, `truth`) into the same arrays, overwritten by the next
            step, instead of new ones: for a caller that reads them before stepping again
            (`KnobEnv`, which then allocates no array per step but the observation it returns).
    """

    def __init__(
        self,
        knob: str | KnobSpec,
        seeds: Sequence,
        max_steps: int = 160,
        settle_steps: int = 6,
        calib_steps: int = 10,
        kernel: str | None = None,
        draw_ahead: bool = False,
        reuse_arrays: bool = False,
    ):
        self.spec = get_knob(knob)
        self.draw_ahead = bool(draw_ahead)
        self.reuse_arrays = bool(reuse_arrays)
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
    ROW_STATE = (
        "_flags",
        "_ints",
        "_times",
        "obs",
        "raw",
        "truth",
        "_shared",
        "_lent",
        "_noise",
        "_noise_at",
        "_pcg",
        "_native",
    )
    """Attributes holding per-episode arrays (episodes on axis 0), for `reset_rows`."""

    def reset(self) -> np.ndarray:
        """Grasp, hold for the calibration window, and return o_0 [B, 44] float32."""
        n = self.n
        self._pcg = np.zeros((n, 4), np.uint64)  # the compiled step's PCG64 states (`CompiledStep`)
        if self.kernel == "numba":  # the episodes seeded here: their states, not generators
            self.rngs, u = self._seed_states(draw_count(draw_episode, self.spec))
        else:
            self.rngs, u = [np.random.default_rng(s) for s in self.seeds], None
        # a generator handed in is shared with the caller: its stream is where the episode's reads
        # leave it after every step; a lent one (`draw_ahead`) when its episode ends. The numpy
        # reference draws a shared one read by read, a private or lent one NOISE_AHEAD reads at
        # once (a lent one's state before the block is kept to put it back); the compiled step:
        # `_prepare_draws`
        given = np.array([isinstance(s, np.random.Generator) for s in self.seeds])
        self._shared, self._lent = given & (not self.draw_ahead), given & self.draw_ahead
        self._before_block: list[dict | None] = [None] * n
        self._noise = np.zeros((n, NOISE_AHEAD, 2, N_TAXELS))
        self._noise_at = np.full(n, NOISE_AHEAD)
        self._flags = np.zeros((n, len(FLAG_KEYS)), dtype=bool)
        self._ints = np.zeros((n, len(INT_KEYS)), dtype=np.int64)
        self._times = np.zeros((n, len(TIME_KEYS)))
        knob, grasp, self.sp = draw_batch(draw_episode, self.spec, self.rngs, u)
        self._prepare_draws()  # the compiled step's noise: from the generators' states
        self._index_generators()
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

    def _read(self, forces: np.ndarray, first: bool = False) -> np.ndarray:
        """Read the arrays at the latest 35 Hz sample of the current control period."""
        end = (self.step_index + 1) * CONTROL_DT
        k = np.floor((end - self.phase_t0) * SENSOR_HZ)
        sample = self.phase_t0 + k / SENSOR_HZ
        dt = np.maximum(sample - self.last_sample, 0.0) if not first else np.zeros(self.n)
        self.last_sample = sample
        self.step_index += 0 if first else 1
        if self.kernel == "numba":  # the grasp and hold: the compiled sensor rows
            return self._read_compiled(forces, dt[:, None])
        self._draw_noise(self._private, self._shared_rows)
        slot = np.minimum(self._noise_at, NOISE_AHEAD - 1)
        self._noise_at += 1
        draws = self._noise[self.rows, slot]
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
                if self._lent[b]:
                    self._before_block[b] = self.rngs[b].bit_generator.state
                self.rngs[b].standard_normal((NOISE_AHEAD, 2, N_TAXELS), out=self._noise[b])
            self._noise_at[empty] = 0
        done = self._flags[:, kernel.DONE]
        for b, draw, out in shared:  # the generator's standard_normal, the buffer's last read
            if not done[b]:
                draw(out=out)

    def _give_back(self, rows) -> None:
        """Put the lent generators of episodes `rows` back to just after their episode's last read."""
        if self.kernel == "numba":  # the kernels drew from the lent generators' states: hand those back
            for b in rows[self._native[rows]]:
                set_pcg_state(self.rngs[b], self._pcg[b])
            return
        for b in rows:
            state = self._before_block[b]
            if state is not None:
                self._before_block[b] = None
                used = int(self._noise_at[b])  # the block's reads taken (the episode has ended or is left)
                if used < NOISE_AHEAD:
                    self.rngs[b].bit_generator.state = state
                    self.rngs[b].standard_normal((used, 2, N_TAXELS))

    def sync_generators(self) -> None:
        """Put every lent generator (`draw_ahead`) back to just after its episode's latest read.

        Call it before drawing from them while their episodes still run (an ended episode's
        generator is put back when it ends); the episodes must not be stepped afterwards.
        """
        self._give_back(np.flatnonzero(self._lent & ~self.done))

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
        sub = BatchSim(
            self.spec, seeds, self.max_steps, self.settle_steps, self.calib_steps, self.kernel, self.draw_ahead
        )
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
            self.seeds[b], self.rngs[b], self._before_block[b] = seeds[i], sub.rngs[i], sub._before_block[i]
        self._index_generators()
        return obs

    def _index_generators(self) -> None:
        """The episodes whose noise numpy draws read by read, and those it draws `NOISE_AHEAD` reads at once.

        Read by read: in the numpy reference the shared generators, in the compiled step every
        episode the kernels do not draw themselves (`CompiledStep._prepare_draws`); at once:
        the numpy reference's other episodes (the compiled step has none).
        """
        by_read = ~self._native if self.kernel == "numba" else self._shared
        self._shared_rows = [
            (b, self.rngs[b].standard_normal, self._noise[b, NOISE_AHEAD - 1]) for b in np.flatnonzero(by_read)
        ]
        self._private = np.flatnonzero(~(by_read | self._native))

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
            if not (type(actions) is np.ndarray and actions.dtype == np.int64 and actions.shape == (self.n,)):
                actions = _validate_actions(actions, self.n, check_range=False)
            out = self._step_compiled(actions)  # the kernel checks the range
        else:
            out = self._step_reference(_validate_actions(actions, self.n))
        if self.draw_ahead:
            self._give_back(np.flatnonzero(self._lent & (out[2] | out[3])))  # the episodes that ended
        return out

    @property
    def failure(self) -> list[str | None]:
        """Per episode: the failure reason, or None (success, or still running)."""
        return [None if c == 0 else FAILURES[c - 1] for c in self.code]

    def click_time(self) -> np.ndarray:
        """[B] seconds from reset to the step of the click (NaN if none)."""
        return np.where(self.click_step >= 0, self.click_step * CONTROL_DT, np.nan)
