"""The PR2 fingertip: 22 pressure cells per finger, and contact patches on them.

The layout comes from the robot's own driver geometry (see
`pr2_fingertip_layout.csv`): per finger 15 pad cells (5 rows x 3 columns,
6.0 x 5.6 mm, 1600 counts/N), 2 side cells (400 counts/N), 4 tip cells and
1 back cell (600 counts/N). The second finger is the first mirrored in y and
z, so both are described in their own local frame by the same table: x runs
along the finger toward the tip, z across the pad.

`contact_forces` turns a contact state (normal force, where the knob touches,
the torque felt at the fingertip) into the force on each of the 44 cells.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources

import numpy as np

N_CELLS = 22
N_TAXELS = 2 * N_CELLS
PAD_HALF_WIDTH_MM = 8.4  # the pad spans 3 x 5.6 mm across z
PAD_TIP_X_MM = 29.5  # distal edge of the first pad row
SATURATION_PA = 206_843.0  # ~30 psi: the PR2 cells saturate near this pressure


@dataclass(frozen=True)
class FingertipLayout:
    """Geometry of one fingertip's 22 cells, in the finger's local frame (mm).

    Attributes:
        region: [22] region names ("pad", "side(+z)", "tip-front(-z)", ...).
        center: [22, 3] cell centres (x, y, z).
        size: [22, 2] cell sizes (along x or the long side, across).
        normal: [22, 3] outward normals.
        counts_per_n: [22] the driver's sensitivity.
    """

    region: tuple[str, ...]
    center: np.ndarray
    size: np.ndarray
    normal: np.ndarray
    counts_per_n: np.ndarray

    @property
    def pad(self) -> np.ndarray:
        """Indices of the 15 pad cells."""
        return np.array([i for i, r in enumerate(self.region) if r == "pad"])

    def saturation_force(self) -> np.ndarray:
        """[22] force (N) at which each cell saturates (30 psi over its area)."""
        area_m2 = self.size[:, 0] * self.size[:, 1] * 1e-6
        return SATURATION_PA * area_m2

    def mirrored(self) -> "FingertipLayout":
        """The other finger: y and z flipped."""
        flip = np.array([1.0, -1.0, -1.0])
        return FingertipLayout(self.region, self.center * flip, self.size, self.normal * flip, self.counts_per_n)


def load_layout() -> FingertipLayout:
    """Read the packaged PR2 fingertip layout (one finger, 22 cells)."""
    text = resources.files("haptic_click.sim").joinpath("pr2_fingertip_layout.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    if len(rows) != N_CELLS:
        raise RuntimeError(f"fingertip layout has {len(rows)} cells, expected {N_CELLS}")
    f = lambda *keys: np.array([[float(r[k]) for k in keys] for r in rows])  # noqa: E731
    return FingertipLayout(
        region=tuple(r["region"] for r in rows),
        center=f("cx_mm", "cy_mm", "cz_mm"),
        size=f("size1_mm", "size2_mm"),
        normal=f("nx", "ny", "nz"),
        counts_per_n=f("counts_per_N")[:, 0],
    )


LAYOUT = load_layout()
_PAD = LAYOUT.pad


def mirror_cells(layout: FingertipLayout = LAYOUT) -> np.ndarray:
    """[22] for each cell, the cell at its mirror image across the pad's midline (z -> -z).

    The layout is symmetric so (pad columns, side, tip cells exchanged; the middle column
    and the back cell are their own images), and so is `contact_forces`: a contact at
    ``-z_c`` carrying ``-torque`` loads cell ``mirror[i]`` as the original loads cell ``i``.

    Raises:
        RuntimeError: a layout without that symmetry.
    """
    image = layout.center * np.array([1.0, 1.0, -1.0])
    dist = np.linalg.norm(layout.center[None] - image[:, None], axis=-1)
    mirror = dist.argmin(axis=1)
    symmetric = (
        np.allclose(dist[np.arange(len(mirror)), mirror], 0.0)  # every cell has an image
        and np.array_equal(np.sort(mirror), np.arange(N_CELLS))  # a permutation
        and np.array_equal(layout.counts_per_n[mirror], layout.counts_per_n)  # of the same sensitivity
    )
    if not symmetric:
        raise RuntimeError("the fingertip layout is not symmetric across the pad's midline")
    return mirror


MIRROR_Z = np.concatenate([mirror_cells() + f * N_CELLS for f in range(2)])
"""[44] channel permutation of a knob frame (both fingers) mirrored across the pads' midline: the
frame of the mirror-image grasp turning the other way (`ELBOConfig.channel_mirror`)."""
# pad cells: 6.0 mm along x (row pitch), 5.6 mm across z (column pitch)
_ROW_X = LAYOUT.center[_PAD, 0].reshape(5, 3)[:, 0]  # 26.5 ... 2.5 mm
_COL_Z = LAYOUT.center[_PAD, 2].reshape(5, 3)[0]  # +5.6, 0, -5.6 mm
_SIDE_P = LAYOUT.region.index("side(+z)")
_SIDE_N = LAYOUT.region.index("side(-z)")
_TIP = np.array([i for i, r in enumerate(LAYOUT.region) if r.startswith("tip")])
_BACK = LAYOUT.region.index("back")
_XK = (_ROW_X[:, None] + np.array([-2.0, 0.0, 2.0])).ravel()  # [15] along x: 3 points per 6 mm row
_TIP_W = np.array([0.2, 0.3, 0.3, 0.2])


def _phi(x):
    """Standard normal CDF (tanh approximation, |error| < 2e-4).

    The cube is x * x * x (exact to the last bit in compiled code too; numpy's
    `x**3` goes through its slow SIMD `pow`). The compiled step computes the
    tanh argument in this order, numpy the tanh, the compiled step the rest.
    """
    return 0.5 * (1.0 + np.tanh(0.7978845608 * (x + 0.044715 * (x * x * x))))


def pad_weights(x_a, x_b, tilt, sigma_mm) -> np.ndarray:
    """[B, 5] the contact's weight on each pad row (the normal force times these, times the column weights,
    loads the pad): its line density along x sampled at 3 points per 6 mm row, fixed by the grasp.

    Args:
        x_a, x_b: [B] proximal and distal ends of the contact along the finger (mm).
        tilt: [B] relative pressure gradient along x (1/mm); sigma_mm: [B] blur of the cover (mm).
    """
    xk, s = _XK, sigma_mm[:, None]
    dens = _phi((xk - x_a[:, None]) / s) - _phi((xk - x_b[:, None]) / s)
    dens = np.maximum(dens * (1.0 + tilt[:, None] * (xk - 0.5 * (x_a + x_b)[:, None])), 0.0)
    return dens.reshape(len(x_a), 5, 3).mean(axis=2) * 6.0 / np.maximum(x_b - x_a, 0.5)[:, None]


def contact_forces(shape, normal, z_c, x_a, x_b, tilt, torque, sigma_mm, axial, wx=None):
    """Force on each cell of one finger, for a batch of contacts.

    Args:
        shape: "cylinder", "tapered" or "bar".
        normal: [B] normal force on the finger (N).
        z_c: [B] contact line position across the pad (mm, cylinders; bar: unused).
        x_a: [B] proximal end of the contact along the finger (mm).
        x_b: [B] distal end of the contact (mm).
        tilt: [B] relative pressure gradient along x (1/mm; tapered knob tilt).
        torque: [B] moment carried by this finger about the knob axis (N·m);
            tilts a bar's patch across the columns, shears a cylinder's pad.
        sigma_mm: [B] blur of the silicone cover (mm).
        axial: [B] axial push on the fingertip (N), felt by the tip cells.
        wx: [B, 5] `pad_weights(x_a, x_b, tilt, sigma_mm)` if known (they depend on the grasp only).

    Returns:
        [B, 22] cell forces (N), >= 0.
    """
    b = normal.shape[0]
    out = np.zeros((b, N_CELLS))
    if wx is None:
        wx = pad_weights(x_a, x_b, tilt, sigma_mm)
    s = sigma_mm[:, None]
    if shape == "bar":
        # full-width patch; the moment M tilts the pressure linearly across z
        # (moment balance), clipped where an edge lifts off (|tau| > N W / 3)
        w = 2 * PAD_HALF_WIDTH_MM
        slope = 12.0 * 1000.0 * torque / (normal * w**2)
        wz = np.maximum(1.0 + slope[:, None] * _COL_Z[None, :], 0.0)
        wz = wz / wz.sum(axis=1, keepdims=True)
    else:
        # line contact blurred by the cover; friction-carried torque adds a gradient
        wz = _phi((_COL_Z + 2.8 - z_c[:, None]) / s) - _phi((_COL_Z - 2.8 - z_c[:, None]) / s)
        wz = np.maximum(wz * (1.0 + 8.0 * torque[:, None] * _COL_Z / PAD_HALF_WIDTH_MM), 0.0)
    out[:, _PAD] = (normal[:, None, None] * wx[:, :, None] * wz[:, None, :]).reshape(b, 15)
    # side cells: the contact reaching the pad's edge, and the shear of the carried torque
    shear = 6.0 * np.abs(torque)
    if shape == "bar":
        out[:, _SIDE_P] = 0.05 * normal + 4.0 * np.maximum(torque, 0.0)
        out[:, _SIDE_N] = 0.05 * normal + 4.0 * np.maximum(-torque, 0.0)
    else:
        out[:, _SIDE_P] = 0.2 * normal * _phi((z_c - 6.0) / 2.0) + shear * (torque > 0)
        out[:, _SIDE_N] = 0.2 * normal * _phi((-z_c - 6.0) / 2.0) + shear * (torque < 0)
    out[:, _TIP] = axial[:, None] * _TIP_W
    out[:, _BACK] = 0.02 * normal
    return out


GEO_F = np.concatenate([_COL_Z, _TIP_W, [PAD_HALF_WIDTH_MM]])
"""The geometry the force kernels read: column centres (3), tip weights (4), half the pad's width (mm)."""
GEO_I = np.concatenate([_PAD, [_SIDE_P, _SIDE_N], _TIP, [_BACK]]).astype(np.int64)
"""Cell indices for the force kernels: pad (15, row by row), side(+z), side(-z), tip (4), back."""
