"""The paper's chance controller: the nominal plan with a random rotation amount.

It holds for a short random time, rotates at the nominal speed, and stops
after a rotation amount drawn uniformly from the knob's
`chance_rotation_deg`. It is the data-collection controller and the "chance"
row of Table I. It reads nothing but its own clock.
"""

from __future__ import annotations

import numpy as np

from .knobs import KnobSpec, get_knob
from .pcg64 import seeded_generators


class NominalPlan:
    """The nominal plan with fixed durations: hold `hold` steps, rotate `rotate` steps, stop.

    Args:
        hold: [n] (or scalar) control steps held before rotating.
        rotate: [n] (or scalar) control steps of rotation.
    """

    def __init__(self, hold, rotate):
        self.hold, self.rotate = np.asarray(hold), np.asarray(rotate)
        self.n = int(np.broadcast(self.hold, self.rotate).size)
        self.t = np.zeros(self.n, dtype=np.int64)

    def reset(self, n: int = 1) -> None:
        """Start `n` episodes (the durations broadcast to them)."""
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self.n = n
        self.t = np.zeros(n, dtype=np.int64)

    def act(self, obs):
        """Next phase for each episode: 0 hold, 1 rotate, 2 stop.

        Args:
            obs: [44] or [n, 44] current frames (only their count is used).

        Returns:
            int for a single frame, else [n] int64.
        """
        obs = np.asarray(obs)
        single = obs.ndim == 1
        if (1 if single else obs.shape[0]) != self.n:
            raise ValueError(f"expected {self.n} observation(s), got shape {obs.shape}")
        self.t += 1
        a = np.where(self.t <= self.hold, 0, np.where(self.t <= self.hold + self.rotate, 1, 2))
        return int(a[0]) if single else a


class ChanceController(NominalPlan):
    """Hold, rotate for a random amount, stop.

    Every policy in the project shares this interface: `reset(n)` starts n
    episodes, `act(obs)` maps o_t ([44] or [n, 44]) to a_{t+1}.

    Args:
        knob: knob name or spec (for its nominal speed and rotation range).
        seed: int, `SeedSequence` or `Generator` (one stream for all episodes),
            or a list of them, one per episode (each episode's plan then
            comes from its own generator, whatever the batching).
        hold_steps: range (inclusive) of control steps held before rotating.
    """

    def __init__(self, knob: str | KnobSpec, seed=None, hold_steps: tuple[int, int] = (4, 12)):
        self.spec = get_knob(knob)
        self.per_episode = isinstance(seed, (list, tuple))
        self.seeds = list(seed) if self.per_episode else None
        self.rng = None if self.per_episode else np.random.default_rng(seed)
        self.hold_steps = hold_steps
        # plans from seeds (not from generators, which move on) are the same at every reset: drawn once
        self._plans = None
        self._fixed = self.per_episode and not any(
            isinstance(s, (np.random.Generator, np.random.BitGenerator)) for s in self.seeds
        )
        self.reset(len(self.seeds) if self.per_episode else 1)

    def reset(self, n: int = 1) -> None:
        """Draw the plan of `n` new episodes."""
        super().reset(n)
        if self.per_episode and n != len(self.seeds):
            raise ValueError(f"this controller has plans for {len(self.seeds)} episodes, asked for {n}")
        if self._plans is None or not self._fixed:
            self._plans = self._draw_plans(n)
        self.hold, self.rotate = self._plans

    def _draw_plans(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(hold, rotate)`` [n] of `n` new episodes, from their generators (or the one stream)."""
        lo, hi = self.spec.chance_rotation_deg
        if self.per_episode:
            rngs = seeded_generators(self.seeds) or (np.random.default_rng(s) for s in self.seeds)
            hold, amount = np.empty(n, np.int64), np.empty(n)
            for b, r in enumerate(rngs):  # each episode's generator: its hold, then its amount
                hold[b], amount[b] = r.integers(self.hold_steps[0], self.hold_steps[1] + 1), r.uniform(lo, hi)
        else:
            hold = self.rng.integers(self.hold_steps[0], self.hold_steps[1] + 1, n)
            amount = self.rng.uniform(lo, hi, n)
        return hold, np.maximum(np.rint(amount / self.spec.rotation_speed_dps / 0.05), 1).astype(np.int64)


class ClickOracle:
    """Stop `k` control steps after the simulator's click: an upper bound, not a policy.

    It reads the ground truth (`BatchSim.click_step`) and is the only
    controller that does; `rollout` hands it the simulator through `attach`.
    Hold `hold` steps, rotate until the click, rotate `k` steps more, stop.

    Args:
        k: steps between the click and the stop phase (0: stop in the step after the click).
        hold: steps held before rotating.
    """

    reads_truth = True
    name = "oracle"

    def __init__(self, k: int = 1, hold: int = 5):
        if k < 0 or hold < 0:
            raise ValueError(f"k and hold must be >= 0, got k={k}, hold={hold}")
        self.k, self.hold = int(k), int(hold)
        self.reset()

    def attach(self, sim) -> None:
        """Read the click of `sim` (a `BatchSim` just reset, with as many episodes as `reset(n)`)."""
        if sim.n != self.n:
            raise ValueError(f"the oracle was reset for {self.n} episodes, the simulator has {sim.n}")
        self.sim = sim

    def reset(self, n: int = 1) -> None:
        """Start `n` episodes (call `attach` before the first `act`)."""
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self.n, self.t = n, 0
        self.sim = None

    def act(self, obs):
        """The next phase from the simulator's click (obs gives only the episode count)."""
        if self.sim is None:
            raise RuntimeError("ClickOracle reads the simulator: call attach(sim) after reset(n)")
        single = np.ndim(obs) == 1
        self.t += 1
        c = self.sim.click_step
        stop = (c >= 0) & (self.sim.t >= c + self.k)
        a = np.where(self.t <= self.hold, 0, np.where(stop, 2, 1))
        return int(a[0]) if single else a
