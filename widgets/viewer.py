"""3D viewer: a PR2-style gripper turns a detent knob, its 2 x 22 taxels coloured by pressure.

Built on viser. Everything is drawn from primitives inside one frame, ``/rig``:
its z axis is the knob axis (out of the appliance panel, which is the plane
z = 0) and its unit is the metre. Two child frames move: ``/rig/knob`` turns by
``knob_angle`` and ``/rig/gripper`` by ``gripper_angle``, both about +z (their
difference is slip and finger compliance). Each fingertip carries its 22 cells
in the PR2 driver's layout (``haptic_click/sim/pr2_fingertip_layout.csv``);
cell ``k`` of finger 1 is ``obs[:, k]`` and of finger 2 is ``obs[:, 22 + k]``.

An *episode* is the dict the simulator writes (``check_episode`` documents it).
``KnobViewer`` plays episodes live in a browser, without ever blocking the
caller; ``record`` writes one as a ``.viser`` file that plays with no Python.

Playing a ``.viser`` recording on a static site (no Python server)::

    # 1. write the recording (Python, once)
    from haptic_click.widgets.viewer import record
    record(episode, "site/recordings/fan.viser")
    # 2. copy viser's prebuilt web client next to it (ships with viser; no node
    #    needed; --out-dir must not exist yet; `--no-cached` would rebuild it
    #    from source with node and the network, which we never need)
    viser-build-client --out-dir site/viser-client
    # 3. serve the folder with any static server, e.g.
    cd site && python -m http.server 8000 --bind 127.0.0.1
    # 4. open (the path is fetched by the page, so relative to its URL works too)
    http://127.0.0.1:8000/viser-client/?playbackPath=../recordings/fan.viser

The client plays the recording in a loop, with its own play/pause button, time
scrubber and speed menu; ``&darkMode`` and ``&initialCameraPosition=x,y,z``,
``&initialCameraLookAt=x,y,z`` override the look. Embed it in a docs page with
``<iframe src="../viser-client/?playbackPath=../recordings/fan.viser"
width="100%" height="480"></iframe>`` (both paths relative to the page that
holds the iframe and to ``viser-client/index.html`` respectively). The page
must be served over http(s): ``file://`` cannot fetch the recording. GUI panels
(the info panel, the sliders) are never recorded; phase and click are shown by
an in-scene label and a lamp instead.
"""

from __future__ import annotations

import csv
import importlib.resources
import os
import tempfile
import threading
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import viser
import viser.transforms as vtf

__all__ = ["KnobViewer", "serve", "record", "check_episode", "episode_from_dataset",
           "rest_episode", "load_fingertip_layout", "diverging_rgb"]

MM = 1e-3
PHASES = ("hold", "rotate", "stop")
N_CELLS = 22
#: Knob shapes in mm. ``contact``: half-width where the pads touch it.
KNOB_SHAPES: dict[str, dict[str, float]] = {
    "stirrer": {"d": 22.7, "h": 18.7, "contact": 11.35},
    # Tapered: the thick end (13.1 mm) faces out, the only part the flat pads touch.
    "speaker": {"d_base": 9.1, "d_top": 13.1, "h": 12.8, "contact": 6.55},
    # Bar on a round base; the base keeps the bar clear of the panel.
    "fan": {"width": 25.1, "thick": 8.0, "h": 16.0, "base_d": 28.0, "base_h": 3.0, "contact": 4.0},
}
WELLS_DEG = {"stirrer": (0.0,), "speaker": (0.0,), "fan": (0.0, 45.0, 90.0)}
Z_TIP = 36.0  # mm, fingertip-frame origin above the panel (tip face 4 mm above it)
_RDBU = np.array([[33, 102, 172], [103, 169, 207], [209, 229, 240], [247, 247, 247],
                  [253, 219, 199], [239, 138, 98], [178, 24, 43]], dtype=float)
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
    """The 22 cells of one PR2 fingertip (left finger's tip frame, mm).

    Returns:
        ``{"center": [22, 3], "size": [22, 2], "normal": [22, 3], "region": [22] str}``.
    """
    name = "pr2_fingertip_layout.csv"
    candidates = [Path(__file__).resolve().parent.parent / "sim" / name,  # installed
                  Path(__file__).resolve().parent.parent / "haptic_click" / "sim" / name]  # repo
    try:
        candidates.insert(0, Path(str(importlib.resources.files("haptic_click.sim") / name)))
    except Exception:  # the sim package may not import yet; the file is all we need
        pass
    path = next((p for p in candidates if p.is_file()), None)
    if path is None:
        raise FileNotFoundError(f"{name} not found (looked in {[str(p) for p in candidates]})")
    with open(path, newline="") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: int(r["id"]))
    if [int(r["id"]) for r in rows] != list(range(N_CELLS)):
        raise ValueError(f"{path}: expected cell ids 0..{N_CELLS - 1}")
    col = lambda *keys: np.array([[float(r[k]) for k in keys] for r in rows])  # noqa: E731
    return {"center": col("cx_mm", "cy_mm", "cz_mm"), "size": col("size1_mm", "size2_mm"),
            "normal": col("nx", "ny", "nz"), "region": np.array([r["region"] for r in rows])}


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


def _box(vmin: Sequence[float], vmax: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """(centre, dimensions) in metres of an axis-aligned box given corners in mm."""
    lo, hi = np.asarray(vmin, float), np.asarray(vmax, float)
    return (lo + hi) / 2 * MM, (hi - lo) * MM


def _prism(poly_xz: np.ndarray, y0: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """Convex polygon in the (x, z) plane extruded along y: (vertices [2n, 3], faces)."""
    n = len(poly_xz)
    verts = np.array([[x, y, z] for y in (y0, y1) for x, z in poly_xz]) * MM
    caps = [[0, i, i + 1] for i in range(1, n - 1)] + [[n, n + i + 1, n + i] for i in range(1, n - 1)]
    sides = [f for i in range(n) for f in ([i, (i + 1) % n, n + i], [(i + 1) % n, n + (i + 1) % n, n + i])]
    return verts.astype(np.float32), np.array(caps + sides, dtype=np.uint32)


def _frustum(r0: float, r1: float, h: float, seg: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """Closed tapered cylinder from z=0 (radius r0) to z=h (radius r1), mm in, m out."""
    a = np.linspace(0, 2 * np.pi, seg, endpoint=False)
    ring = lambda r, z: np.stack([r * np.cos(a), r * np.sin(a), np.full(seg, z)], 1)  # noqa: E731
    verts = np.vstack([ring(r0, 0.0), ring(r1, h), [[0, 0, 0], [0, 0, h]]]) * MM
    i, j = np.arange(seg), (np.arange(seg) + 1) % seg
    faces = np.vstack([np.stack([i, j, seg + i], 1), np.stack([j, seg + j, seg + i], 1),
                       np.stack([np.full(seg, 2 * seg), j, i], 1),
                       np.stack([np.full(seg, 2 * seg + 1), seg + i, seg + j], 1)])
    return verts.astype(np.float32), faces.astype(np.uint32)


def check_episode(episode: Mapping[str, Any]) -> dict[str, Any]:
    """Validate an episode dict and return a copy with numpy arrays.

    Keys (``T`` steps of ``dt`` seconds; row t follows CONTRACT.md's time convention):
        ``knob`` "stirrer" | "speaker" | "fan" (required); ``obs`` float [T, 44] in [-1, 1]
        (required; values outside are drawn saturated); ``phase`` int [T] in {0 hold,
        1 rotate, 2 stop}; ``knob_angle``, ``gripper_angle`` float [T] rad; ``click`` bool [T];
        ``q_values`` float [T, 3] or None; ``outcome`` str ("success" or a failure reason);
        ``dt`` float (0.05). Missing optional keys default to zeros / False / None / "" / 0.05.

    Raises:
        ValueError: naming the field, for an unknown knob, a wrong shape or a non-finite value.
    """
    knob = episode.get("knob")
    if knob not in KNOB_SHAPES:
        raise ValueError(f"episode['knob']: {knob!r} is not one of {sorted(KNOB_SHAPES)}")
    obs = np.asarray(episode.get("obs"), dtype=np.float32)
    if obs.ndim != 2 or obs.shape[1] != 2 * N_CELLS or obs.shape[0] < 1:
        raise ValueError(f"episode['obs']: expected shape [T, {2 * N_CELLS}], got {obs.shape}")
    T = obs.shape[0]

    def field(key: str, dtype: Any, shape: tuple[int, ...], default: Any) -> np.ndarray:
        value = episode.get(key)
        arr = np.full(shape, default, dtype) if value is None else np.asarray(value, dtype=dtype)
        if arr.shape != shape:
            raise ValueError(f"episode[{key!r}]: expected shape {list(shape)}, got {list(arr.shape)}")
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise ValueError(f"episode[{key!r}]: contains NaN or inf")
        return arr

    out = {"knob": knob, "obs": field("obs", np.float32, (T, 2 * N_CELLS), 0.0),
           "phase": field("phase", np.int64, (T,), 0),
           "knob_angle": field("knob_angle", np.float64, (T,), 0.0),
           "gripper_angle": field("gripper_angle", np.float64, (T,), 0.0),
           "click": field("click", bool, (T,), False),
           "q_values": None if episode.get("q_values") is None
           else field("q_values", np.float64, (T, 3), 0.0),
           "outcome": str(episode.get("outcome") or ""), "dt": float(episode.get("dt") or 0.05)}
    if np.any((out["phase"] < 0) | (out["phase"] >= len(PHASES))):
        raise ValueError("episode['phase']: values must be 0 (hold), 1 (rotate) or 2 (stop)")
    if out["dt"] <= 0 or not np.isfinite(out["dt"]):
        raise ValueError(f"episode['dt']: must be > 0, got {out['dt']}")
    return out


def episode_from_dataset(ds: Any, i: int, *, q_values: np.ndarray | None = None,
                         knob: str | None = None) -> dict[str, Any]:
    """Build the episode dict of row ``i`` of a ``HapticDataset`` (its first ``lengths[i]`` steps).

    Args:
        ds: a HapticDataset (``obs``, ``actions``, ``lengths``, ``success``, ``truth``, ``meta``).
        i: episode index.
        q_values: optional [T, 3] Q-values to show (e.g. from a policy run on this row).
        knob: overrides ``ds.meta["knob"]``.
    """
    n = int(ds.lengths[i])
    truth, meta = getattr(ds, "truth", None) or {}, getattr(ds, "meta", None) or {}
    steps = lambda key: None if key not in truth else np.asarray(truth[key][i])[:n]  # noqa: E731
    if "failure" in truth:
        outcome = str(np.asarray(truth["failure"])[i]) or "success"
    else:
        outcome = "success" if bool(np.asarray(ds.success)[i]) else "failure"
    return check_episode({"knob": knob or meta.get("knob"), "obs": np.asarray(ds.obs[i])[:n],
                          "phase": np.asarray(ds.actions[i])[:n], "knob_angle": steps("knob_angle"),
                          "gripper_angle": steps("gripper_angle"), "click": steps("click"),
                          "q_values": None if q_values is None else np.asarray(q_values)[:n],
                          "outcome": outcome, "dt": meta.get("dt", 0.05)})


def rest_episode(knob: str = "stirrer") -> dict[str, Any]:
    """One still frame: the gripper at rest on ``knob``, all cells at 0."""
    return check_episode({"knob": knob, "obs": np.zeros((1, 2 * N_CELLS)), "outcome": "no episode"})
