"""The three knobs of the paper as data: geometry, mechanism and grasp ranges.

Every number is a nominal value with a per-episode spread; the sources are the
paper's measurements (diameters, click angles) and datasheet ranges (switch
clicks <= ~50 mN·m, rotary selectors 0.1-0.6 N·m, walls 10-50 N·m/rad).
`detent_torque` is the mechanism's torque against the travel
angle, shared by the physics and the plots.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

DEG = np.pi / 180.0


@dataclass(frozen=True)
class KnobSpec:
    """One knob: shape, mechanism, grasp and the chance controller's plan.

    Angles are in degrees of travel from the start wall (the knob always turns
    toward increasing travel; the physical direction is drawn per episode),
    torques in N·m, forces in N, lengths in mm.
    """

    name: str
    """Key in `KNOBS`."""
    shape: str
    """Contact shape: "cylinder", "tapered" (contact at the thick end only) or "bar"."""
    diameter_mm: float
    """Diameter at the contact (the thick end for a tapered knob; the bar's width)."""
    depth_mm: float
    """Length of the knob along its axis (how deep the fingers can reach)."""
    mechanism: str
    """"switch" (one click, walls at both ends) or "wells" (stoppable detent wells)."""
    click_start_deg: float
    """Travel where the click torque starts to rise (switch) / first well (wells, 0)."""
    click_width_deg: float
    """Angle over which the click is felt (~30 deg switch; the well spacing for wells)."""
    peak_fraction: float
    """Where the torque peak sits inside the click's rising side, 0..1."""
    wall_deg: float
    """Travel of the far wall."""
    detent_peak_nm: float
    """Peak detent torque before snap-through."""
    capture_deg: float = 0.0
    """Wells only: capture half-width of each well (about +-20 deg)."""
    n_wells: int = 0
    """Wells only: number of wells (0, 45, 90 deg: 3)."""
    target_well: int = 1
    """Wells only: the well the task must settle in."""
    friction_nm: float = 0.004
    """Coulomb friction of the shaft T_c."""
    inertia: float = 2.0e-5
    """Effective inertia J of knob plus fingertip pads, kg·m²."""
    grasp_force_n: tuple[float, float] = (6.0, 14.0)
    """Range of the grasp's normal force N per finger."""
    mu_s: tuple[float, float] = (0.6, 1.0)
    """Range of the static friction coefficient pad-knob."""
    break_torque_nm: float = 0.15
    """Wall torque above which the mechanism is near breaking."""
    rotation_speed_dps: float = 40.0
    """Nominal wrist rotation speed of the plan, deg/s."""
    chance_rotation_deg: tuple[float, float] = (10.0, 60.0)
    """The chance controller's random rotation amount, uniform in this range (degrees of wrist)."""
    variation: float = 0.15
    """Relative per-episode spread of the mechanism's angles and torques."""
    free_travel_deg: tuple[float, float] = (0.0, 40.0)
    """Range of the knob's unknown rest position: the free travel left before the mechanism
    (the click's rise, or the first well's capture) starts, uniform per episode. A knob is left
    wherever the last turn released it inside its free play; the robot does not know where."""
    speed_spread: float = 0.25
    """Relative per-episode spread of the wrist's delivered rotation speed around the plan's
    nominal speed (the arm's velocity loop under the knob's load; the policy sees only phases)."""
    stiffness_per_n: tuple[float, float] = (0.15, 0.35)
    """Range of the pads' torsional stiffness per newton of grasp force, N·m/rad/N: a firmer
    grasp loads the silicone cover stiffer, so the knob lags the wrist by tau / k_s, more for a
    stiff click and a light grasp."""

    def replace(self, **changes) -> "KnobSpec":
        """A copy with some fields changed (as `dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)

    @property
    def turns_both_ways(self) -> bool:
        """Whether the physical direction of the turn is drawn per episode: a switch starts at
        either end (`physics.draw_knob_params`), the wells always turn one way. Where it does,
        every grasp's mirror image (across the pads' midline, turning the other way) is an
        episode as likely as the grasp itself (`ReproduceConfig.ours_mirror`)."""
        return self.mechanism == "switch"

    def success_window_deg(self) -> tuple[float, float]:
        """Nominal knob travel range where stopping succeeds (for plots)."""
        if self.mechanism == "switch":
            return (self.click_start_deg + self.click_width_deg, self.wall_deg)
        p, c = self.click_width_deg, self.capture_deg
        k = self.target_well
        return (k * p - c, k * p + c)


KNOBS: dict[str, KnobSpec] = {
    "stirrer": KnobSpec(
        name="stirrer",
        shape="cylinder",
        diameter_mm=22.7,
        depth_mm=18.7,
        mechanism="switch",
        click_start_deg=8.0,
        click_width_deg=30.0,
        peak_fraction=0.8,
        wall_deg=50.0,
        detent_peak_nm=0.045,
        friction_nm=0.004,
        grasp_force_n=(6.0, 14.0),
        break_torque_nm=0.16,
        rotation_speed_dps=40.0,
        chance_rotation_deg=(34.0, 88.0),
    ),
    "speaker": KnobSpec(
        name="speaker",
        shape="tapered",
        diameter_mm=13.1,
        depth_mm=12.8,
        mechanism="switch",
        click_start_deg=6.0,
        click_width_deg=30.0,
        peak_fraction=0.75,
        wall_deg=46.0,
        detent_peak_nm=0.025,
        friction_nm=0.003,
        grasp_force_n=(5.0, 12.0),
        break_torque_nm=0.09,
        rotation_speed_dps=40.0,
        chance_rotation_deg=(28.0, 82.0),
        variation=0.25,
    ),
    "fan": KnobSpec(
        name="fan",
        shape="bar",
        diameter_mm=25.1,
        depth_mm=14.0,
        mechanism="wells",
        click_start_deg=0.0,
        click_width_deg=45.0,
        peak_fraction=0.85,
        wall_deg=105.0,
        detent_peak_nm=0.10,
        capture_deg=20.0,
        n_wells=3,
        target_well=1,
        free_travel_deg=(0.0, 100.0),
        friction_nm=0.01,
        inertia=4.0e-5,
        grasp_force_n=(20.0, 30.0),
        break_torque_nm=0.35,
        rotation_speed_dps=45.0,
        chance_rotation_deg=(38.0, 153.0),
    ),
}
"""The paper's three knobs by name."""

KNOB_NAMES: tuple[str, ...] = tuple(KNOBS)
"""Their names, in the paper's order: the one knob tuple of the package."""


def get_knob(knob: str | KnobSpec) -> KnobSpec:
    """Look a knob up by name, or pass a `KnobSpec` through.

    Raises:
        ValueError: for an unknown name.
    """
    if isinstance(knob, KnobSpec):
        return knob
    if knob not in KNOBS:
        raise ValueError(f"unknown knob {knob!r}; choose one of {sorted(KNOBS)}")
    return KNOBS[knob]


def switch_torque(u, start, width, frac, peak, snap):
    """Detent torque of a switch click against travel `u` (rad), elementwise.

    The torque rises over `frac * width` to `peak`, drops to -peak/2 over the
    snap width `snap` (steeper than the finger coupling: snap-through), then
    returns to zero by the click's end. Arrays broadcast.
    """
    u_peak = start + frac * width
    end = start + width
    rise = peak * np.clip((u - start) / (frac * width), 0.0, 1.0) ** 1.5
    drop = peak - 1.5 * peak * np.clip((u - u_peak) / snap, 0.0, 1.0)
    back = -0.5 * peak * np.clip((end - u) / (end - u_peak - snap), 0.0, 1.0)
    return np.where(
        u < u_peak, np.where(u > start, rise, 0.0), np.where(u < u_peak + snap, drop, np.where(u < end, back, 0.0))
    )


def wells_torque(u, spacing, capture, peak, snap, n_wells):
    """Detent torque of a row of stoppable wells against travel `u` (rad).

    Each well at k*spacing pushes back over its forward capture (rising to
    `peak` just before the crest, then dropping to zero over `snap`: the
    snap-through) and pulls forward on its back side; between captures the
    torque is zero, so a knob left there stays stuck. Arrays broadcast.
    """
    k = np.clip(np.round(u / spacing), 0, n_wells - 1)
    d = u - k * spacing  # offset from the nearest well
    top = capture - snap
    fwd = np.where(d < top, peak * d / top, peak * np.clip((capture - d) / snap, 0.0, 1.0))
    fwd = np.where(d > capture, 0.0, fwd)
    y = np.clip(-d / capture, 0.0, 1.0)  # back side: 0 at the well, 1 at the capture edge
    back = -0.6 * peak * np.where(y < 0.9, y / 0.9, (1.0 - y) / 0.1)
    back = np.where((k == 0) & (d < 0), 0.0, back)  # nothing before the first well
    return np.where(d >= 0, fwd, back)
