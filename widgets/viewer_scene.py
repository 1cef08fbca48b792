"""What the viewer draws: the episode dict that drives it, and the scene's geometry.

**Episode.** ``check_episode`` defines the dict the simulator writes (one
episode, ``T`` steps); ``episode_from_dataset`` builds it from a HapticDataset
row and ``episodes_for_cli`` from data or a policy run (for ``haptic-click view``).

**Geometry.** The PR2 fingertip layout, the three knobs and the gripper. Sizes
are in millimetres here and sent to viser in metres (``MM``). ``/rig`` has z
along the knob axis, out of the panel (z = 0). A fingertip frame (the PR2
driver's, see ``load_fingertip_layout``) has x along the finger toward the tip
and its pad facing -y; in the gripper frame its x is -z (the tip points at the
panel), its y is +y and its z is +x. Finger 2 is finger 1 with y and z flipped
(a 180 degree turn about the finger axis). Nothing here starts a server.
"""

from __future__ import annotations

import csv
import importlib.resources
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import viser.transforms as vtf

from haptic_click import sim

MM = 1e-3
N_CELLS = 22
PHASES = sim.PHASES  # the phase names a_t = 0, 1, 2 (one source: the simulator)
#: Knob shapes in mm. ``contact``: half-width where the pads touch it.
KNOB_SHAPES: dict[str, dict[str, float]] = {
    "stirrer": {"d": 22.7, "h": 18.7, "contact": 11.35},
    # Tapered: the thick end (13.1 mm) faces out, the only part the flat pads touch.
    "speaker": {"d_base": 9.1, "d_top": 13.1, "h": 12.8, "contact": 6.55},
    # Bar on a round base; the base keeps the bar clear of the panel.
    "fan": {"width": 25.1, "thick": 8.0, "h": 16.0, "base_d": 28.0, "base_h": 3.0, "contact": 4.0},
}
WELLS_DEG = {"stirrer": (0.0,), "speaker": (0.0,), "fan": (0.0, 45.0, 90.0)}
Z_TIP = 36.0  # mm, fingertip-frame origin above the panel (tip cells 4.6 mm above it)
LINK_DZ, PALM_Y = 48.0, 34.0  # mm, finger link rise and where it meets the palm (|y|)
_RDBU = np.array([[33, 102, 172], [103, 169, 207], [209, 229, 240], [247, 247, 247],
                  [253, 219, 199], [239, 138, 98], [178, 24, 43]], dtype=float)
# Fingertip frame -> gripper frame: x_f (toward the tip) = -z, y_f = +y, z_f = +x.
_R_FINGER = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
_MIRROR = np.diag([1.0, -1.0, -1.0])  # finger 2: flip y and z (a 180 deg turn about x_f)


def check_episode(episode: Mapping[str, Any]) -> dict[str, Any]:
    """Validate an episode dict and return a copy with numpy arrays.

    Keys (``T`` steps of ``dt`` seconds; row t: phase a_t was executed, then o_t was read):
        ``knob`` "stirrer" | "speaker" | "fan" (required); ``obs`` float [T, 44] in [-1, 1]
        (required; values outside are drawn saturated); ``phase`` int [T] in {0 hold,
        1 rotate, 2 stop}; ``knob_angle``, ``gripper_angle`` float [T] rad; ``click`` bool [T];
        ``q_values`` float [T, 3] or None (NaN rows: no decision at that step);
        ``outcome`` str ("success" or a failure reason);
        ``dt`` float (0.05); ``name`` str (a label for menus). Missing optional keys default
        to zeros / False / None / "" / 0.05 / "".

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
        bad = np.isinf(arr) if key == "q_values" else ~np.isfinite(arr)  # NaN Q row: no decision
        if arr.dtype.kind == "f" and bad.any():
            raise ValueError(f"episode[{key!r}]: contains {'inf' if key == 'q_values' else 'NaN or inf'}")
        return arr

    out = {"knob": knob, "obs": field("obs", np.float32, (T, 2 * N_CELLS), 0.0),
           "phase": field("phase", np.int64, (T,), 0),
           "knob_angle": field("knob_angle", np.float64, (T,), 0.0),
           "gripper_angle": field("gripper_angle", np.float64, (T,), 0.0),
           "click": field("click", bool, (T,), False),
           "q_values": None if episode.get("q_values") is None
           else field("q_values", np.float64, (T, 3), 0.0),
           "outcome": str(episode.get("outcome") or ""), "dt": float(episode.get("dt") or 0.05),
           "name": str(episode.get("name") or "")}
    if np.any((out["phase"] < 0) | (out["phase"] >= len(PHASES))):
        raise ValueError("episode['phase']: values must be 0 (hold), 1 (rotate) or 2 (stop)")
    if out["dt"] <= 0 or not np.isfinite(out["dt"]):
        raise ValueError(f"episode['dt']: must be > 0, got {out['dt']}")
    return out


def episode_from_dataset(ds: Any, i: int, *, q_values: np.ndarray | None = None,
                         knob: str | None = None, name: str = "") -> dict[str, Any]:
    """Build the episode dict of row ``i`` of a ``HapticDataset`` (its first ``lengths[i]`` steps).

    The viewer's subset of ``haptic_click.widgets.episodes.episode_from_dataset``, whose
    richer dicts play here as they are; this one only needs the dataset's arrays.

    Args:
        ds: a HapticDataset (``obs``, ``actions``, ``lengths``, ``success``, ``truth``, ``meta``).
        i: episode index.
        q_values: optional [T, 3] Q-values to show (e.g. from a policy run on this row).
        knob: overrides ``ds.meta["knob"]``.
        name: label for menus.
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
                          "outcome": outcome, "dt": meta.get("control_dt", meta.get("dt", 0.05)),
                          "name": name})


def rest_episode(knob: str = "stirrer") -> dict[str, Any]:
    """One still frame: the gripper at rest on ``knob``, all cells at 0."""
    return check_episode({"knob": knob, "obs": np.zeros((1, 2 * N_CELLS)), "outcome": "no episode"})


def as_episodes(episodes: Any) -> list[dict[str, Any]]:
    """None, one episode dict, a sequence of them, or a HapticDataset -> list of checked dicts."""
    if episodes is None:
        return [rest_episode()]
    if isinstance(episodes, Mapping):
        return [check_episode(episodes)]
    if hasattr(episodes, "lengths") and hasattr(episodes, "obs"):
        return [episode_from_dataset(episodes, i) for i in range(len(episodes.lengths))]
    out = [check_episode(ep) for ep in episodes]
    if not out:
        raise ValueError("episodes: empty")
    return out


def episodes_for_cli(knob: str, run: str | os.PathLike | None = None, episode: int = 0,
                     seed: int = 0, n: int = 6) -> list[dict[str, Any]]:
    """Episodes for ``haptic-click view``: ``n`` consecutive ones, episode ``episode`` first.

    Args:
        knob: "stirrer", "speaker" or "fan".
        run: a ``haptic-click reproduce`` folder: fresh closed-loop episodes (the "evaluate"
            seed stream, as ``closed_loop``) under its learned policy ``ours``
            (`haptic_click.reproduce.load_policy`: its first seed), with its Q-values. None: chance-controller
            data, the standard dataset knobs-v2 for seed 0, freshly collected otherwise.
        episode: index of the first episode (in the dataset, or in the evaluation stream).
        seed: dataset / evaluation seed.
        n: how many episodes to offer in the menu.
    """
    import haptic_click as hc

    if run is None:
        ds = (hc.load_standard("knobs-v2", knob) if seed == 0
              else hc.collect(knob, (episode + n + 1) // 2, (episode + n + 1) // 2, seed=seed,
                                   progress=False))
        if not 0 <= episode < len(ds):
            raise ValueError(f"--episode {episode}: the {knob} data has {len(ds)} episodes")
        return [episode_from_dataset(ds, i, name=f"{knob} #{i}")
                for i in range(episode, min(episode + n, len(ds)))]
    from types import SimpleNamespace

    from haptic_click.control.policy import QRecorder

    from haptic_click.reproduce import load_policy

    policy = QRecorder(load_policy(run, knob))
    sim = hc.sim.BatchSim(knob, hc.sim.episode_seeds(seed, "evaluate", episode, episode + n))
    out = hc.sim.rollout(sim, policy)
    q = np.stack(policy.q + policy.q[-1:], axis=1)  # Q(s_t, .) of row t; the last row repeats
    ds = SimpleNamespace(obs=out["obs"], actions=out["actions"], lengths=out["lengths"],
                         success=out["success"], truth=out, meta={"knob": knob})
    return [episode_from_dataset(ds, b, q_values=q[b], name=f"{knob} #{episode + b} ours")
            for b in range(n)]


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
    faces = np.vstack([np.stack([i, j, seg + i], 1), np.stack([j, seg + j, seg + i], 1),
                       np.stack([np.full(seg, 2 * seg), j, i], 1),
                       np.stack([np.full(seg, 2 * seg + 1), seg + i, seg + j], 1)])
    return verts.astype(np.float32), faces.astype(np.uint32)


def add_knob(scene: Any, name: str, knob: str, panel: str = "/rig/panel") -> list[Any]:
    """Knob ``knob`` under frame ``name`` (angle 0 along +x), ticks on ``panel``. Returns the ticks."""
    s, dark, red = KNOB_SHAPES[knob], (40, 40, 46), (225, 35, 35)
    if knob == "stirrer":
        scene.add_cylinder(f"{name}/body", radius=s["d"] / 2 * MM, height=s["h"] * MM,
                           color=dark, position=(0, 0, s["h"] / 2 * MM))
        top, reach, base_r = s["h"], s["d"] / 2, s["d"] / 2
    elif knob == "speaker":
        scene.add_mesh_simple(f"{name}/body", *_frustum(s["d_base"] / 2, s["d_top"] / 2, s["h"]),
                              color=dark)
        top, reach, base_r = s["h"], s["d_top"] / 2, s["d_base"] / 2
    else:
        scene.add_cylinder(f"{name}/base", radius=s["base_d"] / 2 * MM, height=s["base_h"] * MM,
                           color=dark, position=(0, 0, s["base_h"] / 2 * MM))
        w, th, b = s["width"] / 2, s["thick"] / 2, s["base_h"]
        c, d = box_mm((-w, -th, b), (w, th, b + s["h"]))
        scene.add_box(f"{name}/bar", dimensions=d, color=dark, position=c)
        top, reach, base_r = b + s["h"], w, s["base_d"] / 2
    c, d = box_mm((0, -0.9, top), (reach, 0.9, top + 0.6))  # marker line on the face, along +x
    scene.add_box(f"{name}/marker", dimensions=d, color=red, position=c)
    c, d = box_mm((base_r - 1, -0.9, 0), (base_r + 7, 0.9, 1.5))  # pointer needle at the base
    scene.add_box(f"{name}/pointer", dimensions=d, color=red, position=c)
    ticks = []
    for k, deg in enumerate(WELLS_DEG[knob]):
        rot = vtf.SO3.from_z_radians(np.deg2rad(deg))
        c, d = box_mm((base_r + 9, -0.7, 0), (base_r + 15, 0.7, 0.4))
        ticks.append(scene.add_box(f"{panel}/tick{k}", dimensions=d, color=(30, 30, 30),
                                   position=rot.apply(c), wxyz=rot.wxyz))
    return ticks


def add_gripper(scene: Any, name: str, knob: str, layout: dict[str, np.ndarray]) -> list[Any]:
    """Palm, wrist, two fingers and 2 x 22 cells under frame ``name``. Returns the 44 cell boxes."""
    y0 = KNOB_SHAPES[knob]["contact"] + 15.9  # the pad cells' outer face touches the knob
    rot, size = _cell_rotations(layout["normal"]), layout["size"]
    normal = layout["normal"] / np.linalg.norm(layout["normal"], axis=1, keepdims=True)
    # Tip outline in the (x, z) plane: chamfered where the corner cells sit (normal 0.57, -0.82).
    poly = np.array([(-4, -11.5), (24.5, -11.5), (31, -7), (31, 7), (24.5, 11.5), (-4, 11.5)])
    cells = []
    for f, mirror in enumerate((np.eye(3), _MIRROR)):
        fn = f"{name}/finger{f + 1}"
        scene.add_frame(fn, show_axes=False, wxyz=vtf.SO3.from_matrix(_R_FINGER).wxyz,
                        position=(0.0, (y0 if f == 0 else -y0) * MM, Z_TIP * MM))
        v, faces = _prism(poly, -15.0, -4.0)
        scene.add_mesh_simple(f"{fn}/tip", v @ mirror.T, faces, color=(175, 180, 188),
                              opacity=0.3, side="double", flat_shading=True)
        # Proximal link: from the tip's back up and out to the palm (PR2 fingers splay).
        a, b = np.array([-4.0, -9.0, 0.0]), np.array([-LINK_DZ, PALM_Y - y0, 0.0])
        link = vtf.SO3.from_z_radians(np.arctan2(*(b - a)[1::-1])).as_matrix()
        scene.add_box(f"{fn}/link", dimensions=(np.linalg.norm(b - a) * MM, 8 * MM, 18 * MM),
                      color=(95, 100, 112), position=mirror @ (a + b) / 2 * MM,
                      wxyz=vtf.SO3.from_matrix(mirror @ link).wxyz)
        for k in range(N_CELLS):
            centre = (layout["center"][k] + 0.4 * normal[k]) * MM
            scene_k = scene.add_box(
                f"{fn}/cell{k:02d}", dimensions=(*(size[k] * 0.86 * MM), 1.0 * MM),
                color=(247, 247, 247), position=mirror @ centre,
                wxyz=vtf.SO3.from_matrix(mirror @ rot[k]).wxyz)
            cells.append(scene_k)
    zp = Z_TIP + LINK_DZ  # bottom of the palm
    c, d = box_mm((-22, -PALM_Y - 6, zp), (22, PALM_Y + 6, zp + 28))
    scene.add_box(f"{name}/palm", dimensions=d, color=(70, 75, 88), position=c)
    scene.add_cylinder(f"{name}/wrist", radius=15 * MM, height=30 * MM, color=(120, 126, 138),
                       position=(0, 0, (zp + 43) * MM))
    c, d = box_mm((13.5, -2.5, zp + 30), (16, 2.5, zp + 56))  # stripe: wrist roll is visible
    scene.add_box(f"{name}/wrist_stripe", dimensions=d, color=(240, 150, 30), position=c)
    return cells
