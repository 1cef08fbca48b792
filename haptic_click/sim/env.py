"""`KnobEnv`: one grasp-and-turn episode as a Gymnasium environment."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .batch import BatchSim
from .fingertip import N_TAXELS
from .kernel import DONE, resolve_kernel
from .knobs import KnobSpec, get_knob


def check_positive_int(name: str, value) -> int:
    """`value` as an int if it is an integer >= 1, else a one-line ValueError naming `name`."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


class KnobEnv(gym.Env):
    """Turn a knob until it clicks, feeling it only through two tactile arrays.

    A PR2-style gripper has grasped the knob; every 50 ms the agent picks the
    phase of the nominal plan. The episode ends a few steps after the stop,
    or at once when the grasp slips or the mechanism nearly breaks. This is a
    thin wrapper over a `BatchSim` of one episode; a `BatchSim` with the same
    seed gives exactly the same episode.

    ## Observation Space
    `Box(-1, 1, (44,), float32)`: the 2 x 22 cells of the fingertips, offset
    at grasp, scaled per cell so the stationary hold stays within 0.05,
    clipped (the paper's normalisation). Cells 0-21 are the first finger in
    the order of `pr2_fingertip_layout.csv`, 22-43 the second (mirrored).

    ## Action Space
    `Discrete(3)`: 0 hold (before rotation), 1 rotate at the nominal speed,
    2 stop. The plan only moves forward: the executed phase is the largest
    asked so far.

    ## Rewards
    The expert label: +1 at frames where the task has succeeded (stopped with
    the click completed and the knob in its stoppable window), -1 from the
    first failure on and at stopped frames outside the window (0 while a
    stopped knob still moves on toward it), 0 otherwise.

    ## Info
    `success` (bool), `failure` (reason string or None), `t`, `click_step`
    and the ground truth of the step (`knob_angle`, `gripper_angle`,
    `contact_torque`, `click`, `slip`, `wall`) — for scoring, never for a policy.

    Args:
        knob: knob name ("stirrer", "speaker", "fan") or a `KnobSpec`.
        seed: seed used by the first `reset()` when it is given none.
        max_steps: truncation horizon in control steps.
        render_mode: unused (rendering lives in `haptic_click.widgets`).
        kernel: "numba" (compiled) or "numpy" (the reference); None reads
            `$HAPTIC_CLICK_KERNEL` (default "numba"). Both give the same episodes.
    """

    metadata = {"render_modes": [], "render_fps": 20}

    def __init__(
        self,
        knob: str | KnobSpec = "stirrer",
        seed: int | None = None,
        max_steps: int = 160,
        render_mode: str | None = None,
        kernel: str | None = None,
    ):
        self.knob: KnobSpec = get_knob(knob)
        self.kernel = resolve_kernel(kernel)
        self.max_steps = check_positive_int("max_steps", max_steps)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-1.0, 1.0, (N_TAXELS,), np.float32)
        self.action_space = spaces.Discrete(3)
        self._first_seed = seed
        self._action = np.zeros(1, dtype=np.int64)
        self.sim: BatchSim | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None and self._first_seed is not None:
            seed, self._first_seed = self._first_seed, None
        super().reset(seed=seed)
        self.sim = BatchSim(
            self.knob, [self.np_random], max_steps=self.max_steps, kernel=self.kernel, reuse_arrays=True
        )
        obs = self.sim.reset()[0]
        return obs, self._info()

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        if self.sim._flags[0, DONE]:
            raise RuntimeError("the episode is over; call reset()")
        if type(action) is not int or not 0 <= action <= 2:  # the common case is checked first
            action = self._check_action(action)
        self._action[0] = action
        obs, reward, terminated, truncated = self.sim.step(self._action)
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), self._info()

    def _check_action(self, action) -> int:
        a = np.asarray(action) if isinstance(action, (np.ndarray, np.generic)) else action
        if isinstance(a, np.ndarray):
            if a.shape != () or not np.issubdtype(a.dtype, np.integer):
                raise ValueError(f"invalid action {action!r}: expected a scalar integer 0, 1 or 2")
            a = int(a)
        if isinstance(a, bool) or not isinstance(a, int) or not self.action_space.contains(a):
            raise ValueError(f"invalid action {action!r}: expected 0 (hold), 1 (rotate) or 2 (stop)")
        return a

    def _info(self) -> dict[str, Any]:
        info = self.sim.episode_info(0)  # Python bools, ints and floats
        info["t"] = self.sim.t
        return info
