"""From the grasp and the knob's state to the force on each of the 44 cells.

The grasp is drawn per episode: normal force, where along and across the pads
the knob touches, the tilt of a tapered knob, the cover's blur, the offset
between wrist and knob axes (as the wrist turns, the offset changes the
squeeze and slides the contact across the pad: the main source of
grasp-to-grasp variation), and the pads' shear compliance (the carried torque
rolls a cylinder's contact line across the columns).
"""

from __future__ import annotations

import numpy as np

from .fingertip import N_CELLS, N_TAXELS, PAD_TIP_X_MM, contact_forces, pad_weights
from .kernel import GRASP_KEYS
from .knobs import KnobSpec


def draw_grasp_params(spec: KnobSpec, rng: np.random.Generator) -> dict[str, float]:
    """One episode's grasp (lengths in mm, forces in N); all randomness from `rng`."""
    p: dict[str, float] = {}
    p["tip_gap"] = rng.uniform(0.5, 4.0)
    if spec.shape == "tapered":  # flat pads touch only the thick end: a short patch
        p["insert"] = rng.uniform(0.6, 1.0) * spec.depth_mm
        p["patch"] = rng.uniform(2.0, 5.0)
        p["tilt"] = rng.uniform(-0.12, 0.12)
        p["z_spread"] = 3.0
    else:
        p["insert"] = rng.uniform(0.55, 1.0) * spec.depth_mm
        p["patch"] = p["insert"]
        p["tilt"] = rng.uniform(-0.02, 0.02)
        p["z_spread"] = 1.5
    for f in (1, 2):
        p[f"z0_{f}"] = rng.uniform(-p["z_spread"], p["z_spread"])
    p["sigma"] = rng.uniform(1.8, 2.4)
    p["offset"] = rng.uniform(0.0, 1.0)  # wrist-knob axis offset
    p["offset_angle"] = rng.uniform(0.0, 2 * np.pi)
    p["k_grip"] = rng.uniform(1.0, 3.0)  # squeeze change per mm of offset, N/mm
    p["shear"] = rng.uniform(0.3, 0.5)  # contact roll per N of tangential force, mm/N
    p["axial"] = rng.uniform(0.3, 1.0)
    # wrist gear-mesh vibration while turning (aliased by the 35 Hz sampling)
    p["vib_hz"] = rng.uniform(25.0, 60.0)
    p["vib_n"] = rng.uniform(0.05, 0.3)  # normal-force amplitude, N
    p["vib_phase"] = rng.uniform(0.0, 2 * np.pi)
    return p


class Tactile:
    """Cell forces of B grasps on one knob (the numpy reference; the compiled step has its own copy).

    Args:
        spec: the knob.
        grasp: list of B dicts from `draw_grasp_params` (or the stacked [B] arrays).
        knob: stacked knob parameters (for `normal` and `direction`).
    """

    ROW_STATE = ("g", "normal0", "direction", "x_a", "x_b", "G", "wx")
    """Attributes holding per-episode arrays (episodes on axis 0), for `BatchSim.reset_rows`."""

    def __init__(
        self, spec: KnobSpec, grasp: list[dict[str, float]] | dict[str, np.ndarray], knob: dict[str, np.ndarray]
    ):
        self.spec = spec
        self.g = grasp if isinstance(grasp, dict) else {k: np.array([q[k] for q in grasp]) for k in grasp[0]}
        self.normal0 = knob["normal"]
        self.direction = knob["direction"]
        g = self.g
        self.x_b = PAD_TIP_X_MM - g["tip_gap"]
        # the contact's proximal end; a tapered knob touches only near its thick end
        self.x_a = self.x_b - g["insert"]
        if spec.shape == "tapered":
            self.x_b = self.x_a + g["patch"]
        self.radius_m = spec.diameter_mm / 2000.0
        cols = {**g, "direction": self.direction, "normal0": self.normal0, "x_a": self.x_a, "x_b": self.x_b}
        self.G = np.stack([np.broadcast_to(cols[k], self.x_a.shape) for k in GRASP_KEYS], axis=1)  # [B, 16]
        # [B, 5] pad row weights: fixed per episode (the compiled step reads them)
        self.wx = pad_weights(self.x_a, self.x_b, g["tilt"], g["sigma"])

    def forces(
        self, thg: np.ndarray, ring: np.ndarray, turning: np.ndarray | None = None, time_s: np.ndarray | None = None
    ) -> np.ndarray:
        """[B, 44] cell forces.

        Args:
            thg: [B] wrist angles (rad of travel).
            ring: [B] torque felt at the fingertips (N·m).
            turning: [B] wrist speed as a fraction of nominal (drives the gear vibration).
            time_s: [B] sample instants (s).
        """
        g = self.g
        turn = self.direction * thg
        ey = g["offset"] * (np.cos(g["offset_angle"] - turn) - np.cos(g["offset_angle"]))
        ez = g["offset"] * (np.sin(g["offset_angle"] - turn) - np.sin(g["offset_angle"]))
        normal = self.normal0 + g["k_grip"] * ey
        if turning is not None:
            normal = normal + turning * g["vib_n"] * np.sin(2 * np.pi * g["vib_hz"] * time_s + g["vib_phase"])
        normal = np.maximum(normal, 0.2)
        per_finger = 0.5 * self.direction * ring  # each finger carries half, sign by direction
        roll = g["shear"] * per_finger / (2 * self.radius_m) * 0.5  # tangential N -> mm
        out = np.empty((len(thg), N_TAXELS))
        for f, sign in ((1, 1.0), (2, -1.0)):  # the second finger is mirrored in z
            z_c = g[f"z0_{f}"] + sign * ez + roll
            out[:, (f - 1) * N_CELLS : f * N_CELLS] = contact_forces(
                self.spec.shape, normal, z_c, self.x_a, self.x_b, g["tilt"], per_finger, g["sigma"], g["axial"], self.wx
            )
        return out
