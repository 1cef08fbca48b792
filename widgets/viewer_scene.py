"""What the viewer draws: the scene's geometry (the episodes it plays are `episode_schema`'s dicts).

The PR2 fingertip layout (`sim.LAYOUT`), the three knobs (sizes from their `KnobSpec`) and the
gripper. Sizes
are in millimetres here and sent to viser in metres (``MM``). ``/rig`` has z
along the knob axis, out of the panel (z = 0). A fingertip frame (the PR2
driver's, see ``load_fingertip_layout``) has x along the finger toward the tip
and its pad facing -y; in the gripper frame its x is -z (the tip points at the
panel), its y is +y and its z is +x. Finger 2 is finger 1 with y and z flipped
(a 180 degree turn about the finger axis). Nothing here starts a server.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import viser.transforms as vtf

from haptic_click import sim

from ._moved import moved_from

MM = 1e-3
N_CELLS = sim.N_TAXELS // 2
TAPER = 9.1 / 13.1  # tapered knob: base diameter / face diameter (the pads touch the thick face only)
BAR_THICK, BAR_BASE = 8.0, (28.0, 3.0)  # bar knob: thickness; round base (diameter, height), mm


def knob_shape(knob: str) -> dict[str, float]:
    """Drawing sizes (mm) of a knob from its `KnobSpec`: ``d`` (face diameter or bar length), ``h`` (depth
    above its base), ``contact`` (half-width where the pads touch it), and the taper / bar extras."""
    spec = sim.get_knob(knob)
    d, h = spec.diameter_mm, spec.depth_mm
    if spec.shape == "cylinder":
        return {"d": d, "h": h, "contact": d / 2}
    if spec.shape == "tapered":
        return {"d_base": d * TAPER, "d_top": d, "h": h, "contact": d / 2}
    return {
        "width": d,
        "thick": BAR_THICK,
        "h": h,
        "base_d": BAR_BASE[0],
        "base_h": BAR_BASE[1],
        "contact": BAR_THICK / 2,
    }


def wells_deg(knob: str) -> tuple[float, ...]:
    """Angles (deg) of the ticks on the panel: the wells of a wells knob, else the rest position."""
    spec = sim.get_knob(knob)
    return tuple(k * spec.click_width_deg for k in range(spec.n_wells)) if spec.mechanism == "wells" else (0.0,)


KNOB_SHAPES = {k: knob_shape(k) for k in sim.KNOB_NAMES}
"""`knob_shape` of the paper's knobs."""
WELLS_DEG = {k: wells_deg(k) for k in sim.KNOB_NAMES}
"""`wells_deg` of the paper's knobs."""

Z_TIP = 36.0  # mm, fingertip-frame origin above the panel (tip cells 4.6 mm above it)
LINK_DZ, PALM_Y = 48.0, 34.0  # mm, finger link rise and where it meets the palm (|y|)
_RDBU = np.array(
    [[33, 102, 172], [103, 169, 207], [209, 229, 240], [247, 247, 247], [253, 219, 199], [239, 138, 98], [178, 24, 43]],
    dtype=float,
)
# Fingertip frame -> gripper frame: x_f (toward the tip) = -z, y_f = +y, z_f = +x.
_R_FINGER = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
_MIRROR = np.diag([1.0, -1.0, -1.0])  # finger 2: flip y and z (a 180 deg turn about x_f)


def diverging_rgb(values: np.ndarray) -> np.ndarray:
    """Map normalised readings in [-1, 1] to a blue-white-red colour (ColorBrewer RdBu).

    Args:
        values: any shape, clipped to [-1, 1] (0 is white, +1 is red = more pressure).

    Returns:
        uint8 array of shape ``values.shape + (3,)``.
    """
    v = np.clip(np.asarray(values, dtype=float), -1.0, 1.0)
    stops = np.linspace(-1.0, 1.0, len(_RDBU))
    rgb = np.stack([np.interp(v, stops, _RDBU[:, c]) for c in range(3)], axis=-1)
    return np.round(rgb).astype(np.uint8)


def load_fingertip_layout() -> dict[str, np.ndarray]:
    """The 22 cells of one PR2 fingertip (left finger's tip frame, mm), from the simulator's `sim.LAYOUT`.

    Returns:
        ``{"center": [22, 3], "size": [22, 2], "normal": [22, 3], "region": [22] str}``.
    """
    layout = sim.LAYOUT
    return {
        "center": np.asarray(layout.center, float),
        "size": np.asarray(layout.size, float),
        "normal": np.asarray(layout.normal, float),
        "region": np.array(layout.region),
    }


def _cell_rotations(normal: np.ndarray) -> np.ndarray:
    """Per-cell box axes [22, 3, 3]: columns (long side, across, outward normal)."""
    out = []
    for n in normal / np.linalg.norm(normal, axis=1, keepdims=True):
        u = np.array([1.0, 0.0, 0.0]) - n[0] * n  # long side along the finger when possible
        if np.linalg.norm(u) < 0.3:  # tip-front cells: long side across the finger
            u = np.array([0.0, 0.0, 1.0]) - n[2] * n
        u /= np.linalg.norm(u)
        out.append(np.stack([u, np.cross(n, u), n], axis=1))
    return np.array(out)


def box_mm(vmin: Sequence[float], vmax: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """(centre, dimensions) in metres of an axis-aligned box given corners in mm."""
    lo, hi = np.asarray(vmin, float), np.asarray(vmax, float)
    return (lo + hi) / 2 * MM, (hi - lo) * MM


def _prism(poly_xz: np.ndarray, y0: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """Convex polygon in the (x, z) plane extruded along y: (vertices [2n, 3], faces)."""
    n = len(poly_xz)
    verts = np.array([[x, y, z] for y in (y0, y1) for x, z in poly_xz]) * MM
    caps = [[0, i, i + 1] for i in range(1, n - 1)] + [[n, n + i + 1, n + i] for i in range(1, n - 1)]
    j = (np.arange(n) + 1) % n
    sides = [f for i in range(n) for f in ([i, j[i], n + i], [j[i], n + j[i], n + i])]
    return verts.astype(np.float32), np.array(caps + sides, dtype=np.uint32)


def _frustum(r0: float, r1: float, h: float, seg: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """Closed tapered cylinder from z=0 (radius r0) to z=h (radius r1), mm in, m out."""
    a = np.linspace(0, 2 * np.pi, seg, endpoint=False)
    ring = lambda r, z: np.stack([r * np.cos(a), r * np.sin(a), np.full(seg, z)], 1)  # noqa: E731
    verts = np.vstack([ring(r0, 0.0), ring(r1, h), [[0, 0, 0], [0, 0, h]]]) * MM
    i, j = np.arange(seg), (np.arange(seg) + 1) % seg
    faces = np.vstack(
        [
            np.stack([i, j, seg + i], 1),
            np.stack([j, seg + j, seg + i], 1),
            np.stack([np.full(seg, 2 * seg), j, i], 1),
            np.stack([np.full(seg, 2 * seg + 1), seg + i, seg + j], 1),
        ]
    )
    return verts.astype(np.float32), faces.astype(np.uint32)


def add_knob(scene: Any, name: str, knob: str, panel: str = "/rig/panel") -> list[Any]:
    """Knob ``knob`` under frame ``name`` (angle 0 along +x), ticks on ``panel``. Returns the ticks."""
    s, dark, red = knob_shape(knob), (40, 40, 46), (225, 35, 35)
    if sim.get_knob(knob).shape == "cylinder":
        scene.add_cylinder(
            f"{name}/body", radius=s["d"] / 2 * MM, height=s["h"] * MM, color=dark, position=(0, 0, s["h"] / 2 * MM)
        )
        top, reach, base_r = s["h"], s["d"] / 2, s["d"] / 2
    elif sim.get_knob(knob).shape == "tapered":
        scene.add_mesh_simple(f"{name}/body", *_frustum(s["d_base"] / 2, s["d_top"] / 2, s["h"]), color=dark)
        top, reach, base_r = s["h"], s["d_top"] / 2, s["d_base"] / 2
    else:
        scene.add_cylinder(
            f"{name}/base",
            radius=s["base_d"] / 2 * MM,
            height=s["base_h"] * MM,
            color=dark,
            position=(0, 0, s["base_h"] / 2 * MM),
        )
        w, th, b = s["width"] / 2, s["thick"] / 2, s["base_h"]
        c, d = box_mm((-w, -th, b), (w, th, b + s["h"]))
        scene.add_box(f"{name}/bar", dimensions=d, color=dark, position=c)
        top, reach, base_r = b + s["h"], w, s["base_d"] / 2
    c, d = box_mm((0, -0.9, top), (reach, 0.9, top + 0.6))  # marker line on the face, along +x
    scene.add_box(f"{name}/marker", dimensions=d, color=red, position=c)
    c, d = box_mm((base_r - 1, -0.9, 0), (base_r + 7, 0.9, 1.5))  # pointer needle at the base
    scene.add_box(f"{name}/pointer", dimensions=d, color=red, position=c)
    ticks = []
    for k, deg in enumerate(wells_deg(knob)):
        rot = vtf.SO3.from_z_radians(np.deg2rad(deg))
        c, d = box_mm((base_r + 9, -0.7, 0), (base_r + 15, 0.7, 0.4))
        ticks.append(
            scene.add_box(f"{panel}/tick{k}", dimensions=d, color=(30, 30, 30), position=rot.apply(c), wxyz=rot.wxyz)
        )
    return ticks


def add_gripper(scene: Any, name: str, knob: str, layout: dict[str, np.ndarray]) -> list[Any]:
    """Palm, wrist, two fingers and 2 x 22 cells under frame ``name``. Returns the 44 cell boxes."""
    y0 = knob_shape(knob)["contact"] + 15.9  # the pad cells' outer face touches the knob
    rot, size = _cell_rotations(layout["normal"]), layout["size"]
    normal = layout["normal"] / np.linalg.norm(layout["normal"], axis=1, keepdims=True)
    # Tip outline in the (x, z) plane: chamfered where the corner cells sit (normal 0.57, -0.82).
    poly = np.array([(-4, -11.5), (24.5, -11.5), (31, -7), (31, 7), (24.5, 11.5), (-4, 11.5)])
    cells = []
    for f, mirror in enumerate((np.eye(3), _MIRROR)):
        fn = f"{name}/finger{f + 1}"
        scene.add_frame(
            fn,
            show_axes=False,
            wxyz=vtf.SO3.from_matrix(_R_FINGER).wxyz,
            position=(0.0, (y0 if f == 0 else -y0) * MM, Z_TIP * MM),
        )
        v, faces = _prism(poly, -15.0, -4.0)
        scene.add_mesh_simple(
            f"{fn}/tip", v @ mirror.T, faces, color=(175, 180, 188), opacity=0.3, side="double", flat_shading=True
        )
        # Proximal link: from the tip's back up and out to the palm (PR2 fingers splay).
        a, b = np.array([-4.0, -9.0, 0.0]), np.array([-LINK_DZ, PALM_Y - y0, 0.0])
        link = vtf.SO3.from_z_radians(np.arctan2(*(b - a)[1::-1])).as_matrix()
        scene.add_box(
            f"{fn}/link",
            dimensions=(np.linalg.norm(b - a) * MM, 8 * MM, 18 * MM),
            color=(95, 100, 112),
            position=mirror @ (a + b) / 2 * MM,
            wxyz=vtf.SO3.from_matrix(mirror @ link).wxyz,
        )
        for k in range(N_CELLS):
            centre = (layout["center"][k] + 0.4 * normal[k]) * MM
            scene_k = scene.add_box(
                f"{fn}/cell{k:02d}",
                dimensions=(*(size[k] * 0.86 * MM), 1.0 * MM),
                color=(247, 247, 247),
                position=mirror @ centre,
                wxyz=vtf.SO3.from_matrix(mirror @ rot[k]).wxyz,
            )
            cells.append(scene_k)
    zp = Z_TIP + LINK_DZ  # bottom of the palm
    c, d = box_mm((-22, -PALM_Y - 6, zp), (22, PALM_Y + 6, zp + 28))
    scene.add_box(f"{name}/palm", dimensions=d, color=(70, 75, 88), position=c)
    scene.add_cylinder(
        f"{name}/wrist", radius=15 * MM, height=30 * MM, color=(120, 126, 138), position=(0, 0, (zp + 43) * MM)
    )
    c, d = box_mm((13.5, -2.5, zp + 30), (16, 2.5, zp + 56))  # stripe: wrist roll is visible
    scene.add_box(f"{name}/wrist_stripe", dimensions=d, color=(240, 150, 30), position=c)
    return cells


def add_rig(scene: Any, knob: str, layout: dict[str, np.ndarray]) -> dict[str, Any]:
    """The whole scene under ``/rig``: the panel with its click lamp and label, knob ``knob`` and the gripper.

    Args:
        scene: a viser scene (``server.scene``).
        knob: knob name.
        layout: `load_fingertip_layout`.

    Returns:
        The handles a viewer moves: ``"rig"``, ``"knob"`` and ``"gripper"`` (frames), ``"cells"`` (44
        boxes, obs order), ``"ticks"``, ``"click_lamp"`` and ``"label"``.
    """
    rig = scene.add_frame("/rig", show_axes=False)
    scene.add_frame("/rig/panel", show_axes=False)
    c, d = box_mm((-55, -45, -30), (55, 45, 0))
    scene.add_box("/rig/panel/body", dimensions=d, color=(222, 222, 215), position=c)
    knob_frame = scene.add_frame("/rig/knob", show_axes=False)
    ticks = add_knob(scene, "/rig/knob", knob)
    gripper = scene.add_frame("/rig/gripper", show_axes=False)
    cells = add_gripper(scene, "/rig/gripper", knob, layout)
    lamp = scene.add_icosphere(
        "/rig/panel/click_lamp", radius=4 * MM, color=(90, 90, 90), position=(-42 * MM, -32 * MM, 2 * MM)
    )
    label = scene.add_label(
        "/rig/label", "", position=(-42 * MM, -32 * MM, 9 * MM), anchor="bottom-center", font_screen_scale=1.2
    )
    return {
        "rig": rig,
        "knob": knob_frame,
        "gripper": gripper,
        "cells": cells,
        "ticks": ticks,
        "click_lamp": lamp,
        "label": label,
    }


# `episodes_for_cli` moved to the command line, the episode dict to episodes.py (one release)
__getattr__ = moved_from(__name__)
