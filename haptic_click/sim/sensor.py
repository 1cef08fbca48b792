"""The tactile sensor chain and the paper's normalisation.

Forces on the cells become raw integer counts through: per-cell gain spread,
saturation near 30 psi, creep (first-order, 2-5 % with a 1-10 s time
constant), hysteresis (a play operator 2-5 % of the load), a baseline random
walk, white noise, an offset per cell, rounding to integer counts and the
16-bit range. The arrays are read at 35 Hz; the control loop gets the latest
frame (zero-order hold). `Normaliser` is the paper's preprocessing: subtract
the reading at grasp, scale each cell so the stationary hold stays within
0.05, clip to [-1, 1].
"""

from __future__ import annotations

import numpy as np

from . import kernel as kernel_mod
from .fingertip import LAYOUT, N_TAXELS

COUNTS_MAX = 65535
_CPN = np.tile(LAYOUT.counts_per_n, 2)
_FSAT = np.tile(LAYOUT.saturation_force(), 2)


def draw_sensor_params(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Per-episode sensor parameters for both fingers (44 cells).

    Returns:
        dict of arrays: gain [44], offset [44], noise [1], drift [1], creep [1],
        creep_tau [1], hysteresis [1], phase [1] (first sample time, s).
    """
    return {
        "gain": rng.uniform(0.85, 1.15, N_TAXELS),
        "offset": rng.uniform(400.0, 3000.0, N_TAXELS).round(),
        "noise": rng.uniform(5.0, 15.0, 1),
        "drift": rng.uniform(1.0, 3.0, 1),
        "creep": rng.uniform(0.02, 0.05, 1),
        "creep_tau": rng.uniform(1.0, 10.0, 1),
        "hysteresis": rng.uniform(0.02, 0.05, 1),
        "phase": rng.uniform(0.0, 1.0 / 35.0, 1),
    }


def _row(i: int, doc: str) -> property:
    def get(self) -> np.ndarray:
        return self.S[:, i]

    def set(self, value: np.ndarray) -> None:
        self.S[:, i] = value

    return property(get, set, doc=doc)


class SensorChain:
    """State of the sensor chain for a batch of episodes.

    Args:
        params: dict of stacked per-episode parameters ([B, 44] or [B, 1]).
        force0: [B, 44] cell forces at grasp (the chain starts settled on them).

    This is the numpy reference; the compiled step and the compiled kernel's
    grasp and hold (`kernel.read_sensors`) read and advance the same tables `S` and `Q`.
    """

    ROW_STATE = ("p", "S", "Q")
    """Attributes holding per-episode arrays (episodes on axis 0), for `BatchSim.reset_rows`."""

    def __init__(self, params: dict[str, np.ndarray], force0: np.ndarray):
        self.p = params
        # [B, 5, 44]: gain x counts per newton, offset, then the chain state play, creep, baseline
        self.S = np.zeros((len(force0), len(kernel_mod.SENSOR_ROWS), force0.shape[1]))
        self.S[:, 0] = params["gain"] * _CPN
        self.S[:, 1] = params["offset"]
        self.play = force0
        self.Q = np.ascontiguousarray(np.concatenate([params[k] for k in kernel_mod.SENSOR_SCALARS], axis=1))

    play = _row(2, "[B, 44] the hysteresis play operator's output (N).")
    creep = _row(3, "[B, 44] the creep (fraction of the load).")
    baseline = _row(4, "[B, 44] the baseline random walk (counts).")

    def creep_decay(self, dt: np.ndarray) -> np.ndarray:
        """[B, 1] the creep's step toward its target over `dt` [B, 1] seconds, ``1 - exp(-dt / tau)``."""
        return 1.0 - np.exp(-dt / self.p["creep_tau"])

    def read(self, force: np.ndarray, dt: np.ndarray, noise: np.ndarray, walk: np.ndarray) -> np.ndarray:
        """Advance the chain by `dt` seconds and read raw counts.

        Args:
            force: [B, 44] true cell forces (N) at the sample instant.
            dt: [B, 1] time since the previous read (s).
            noise: [B, 44] standard normal draws for the white noise.
            walk: [B, 44] standard normal draws for the baseline random walk.

        Returns:
            [B, 44] int32 raw counts.
        """
        p = self.p
        width = p["hysteresis"] * force
        self.play = np.clip(self.play, force - width, force + width)
        loaded = np.minimum(self.play, _FSAT)  # the cell saturates near 30 psi
        self.creep += (p["creep"] * loaded - self.creep) * self.creep_decay(dt)
        self.baseline += p["drift"] * np.sqrt(dt) * walk
        counts = p["offset"] + p["gain"] * _CPN * (loaded + self.creep) + self.baseline + p["noise"] * noise
        return np.clip(np.rint(counts), 0, COUNTS_MAX).astype(np.int32)


class Normaliser:
    """The paper's per-episode normalisation, fixed from the grasp and hold.

    Args:
        grasp: [B, 44] raw counts at grasp (subtracted).
        hold: [B, K, 44] raw counts of the stationary hold after the grasp.
        within: stationary readings are scaled to stay within this bound.
        min_counts: floor on the scale (counts per unit) for cells that barely move.
    """

    ROW_STATE = ("offset", "scale")
    """Attributes holding per-episode arrays (episodes on axis 0), for `BatchSim.reset_rows`."""

    def __init__(self, grasp: np.ndarray, hold: np.ndarray, within: float = 0.05, min_counts: float = 2.0):
        self.offset = grasp.astype(np.float64)
        dev = np.abs(hold - self.offset[:, None, :]).max(axis=1)
        self.scale = np.maximum(dev, min_counts) / within

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        """[B, 44] raw counts -> [B, 44] float32 in [-1, 1]."""
        return np.clip((raw - self.offset) / self.scale, -1.0, 1.0).astype(np.float32)
