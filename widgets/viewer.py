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
LINK_DZ, PALM_Y = 48.0, 34.0  # mm, finger link rise and where it meets the palm (|y|)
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


def _as_episodes(episodes: Any) -> list[dict[str, Any]]:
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


def _add_knob(scene: Any, name: str, knob: str) -> list[Any]:
    """Knob ``knob`` under frame ``name``, angle 0 along +x. Returns the panel tick handles."""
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
        c, d = _box((-w, -th, b), (w, th, b + s["h"]))
        scene.add_box(f"{name}/bar", dimensions=d, color=dark, position=c)
        top, reach, base_r = b + s["h"], w, s["base_d"] / 2
    c, d = _box((0, -0.9, top), (reach, 0.9, top + 0.6))  # marker line on the face, along +x
    scene.add_box(f"{name}/marker", dimensions=d, color=red, position=c)
    c, d = _box((base_r - 1, -0.9, 0), (base_r + 7, 0.9, 1.5))  # pointer needle at the base
    scene.add_box(f"{name}/pointer", dimensions=d, color=red, position=c)
    ticks = []
    for k, deg in enumerate(WELLS_DEG[knob]):
        rot = vtf.SO3.from_z_radians(np.deg2rad(deg))
        c, d = _box((base_r + 9, -0.7, 0), (base_r + 15, 0.7, 0.4))
        ticks.append(scene.add_box(f"/rig/panel/tick{k}", dimensions=d, color=(30, 30, 30),
                                   position=rot.apply(c), wxyz=rot.wxyz))
    return ticks


def _add_gripper(scene: Any, name: str, knob: str, layout: dict[str, np.ndarray]) -> list[Any]:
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
                              opacity=0.4, side="double", flat_shading=True)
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
    c, d = _box((-22, -PALM_Y - 6, zp), (22, PALM_Y + 6, zp + 28))
    scene.add_box(f"{name}/palm", dimensions=d, color=(70, 75, 88), position=c)
    scene.add_cylinder(f"{name}/wrist", radius=17 * MM, height=40 * MM, color=(120, 126, 138),
                       position=(0, 0, (zp + 48) * MM))
    c, d = _box((15.5, -2.5, zp + 30), (18, 2.5, zp + 66))  # stripe: wrist roll is visible
    scene.add_box(f"{name}/wrist_stripe", dimensions=d, color=(240, 150, 30), position=c)
    return cells


class KnobViewer:
    """Live viser scene of a gripper turning a knob, with playback controls.

    Never blocks: the server and the playback clock run on background threads;
    ``stop()`` (or leaving a ``with`` block) ends both and frees the port.

    Args:
        episodes: None (a still gripper), an episode dict (``check_episode``), a list of
            them, or a HapticDataset (every row, via ``episode_from_dataset``).
        host: address to bind; 127.0.0.1 by default. Wildcards (0.0.0.0, ::) are refused:
            to view from another machine use ``ssh -L PORT:127.0.0.1:PORT``.
        port: 0 or None picks a free port.
        start: index of the episode shown first.
        verbose: let viser print its banner.

    Attributes:
        server: the ``viser.ViserServer``.
        nodes: scene handles: ``"knob"``, ``"gripper"`` (frames; ``.wxyz``), ``"cells"``
            (44 boxes, obs order; ``.color``), ``"label"``, ``"click_lamp"``, ``"ticks"``, ``"rig"``.
        gui: GUI handles: ``"play"``, ``"time"``, ``"speed"``, ``"loop"``, ``"episode"``, ``"info"``.
        episodes: the checked episode dicts; ``episode`` is the one shown.
    """

    def __init__(self, episodes: Any = None, host: str = "127.0.0.1", port: int | None = None,
                 *, start: int = 0, verbose: bool = False) -> None:
        if host in ("0.0.0.0", "::", ""):
            raise ValueError(f"host={host!r}: bind one address (127.0.0.1); use ssh -L to view remotely")
        self.episodes = _as_episodes(episodes)
        self._layout = load_fingertip_layout()
        self._lock = threading.RLock()
        self._closed = threading.Event()
        self._playing, self._t, self._index, self._knob = False, -1, -1, None
        self.nodes: dict[str, Any] = {}
        self.server = viser.ViserServer(host=host, port=int(port or 0), verbose=verbose)
        self.server.initial_camera.position = (0.085, -0.15, 0.105)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.04)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        self.gui = self._build_gui()
        self.load(int(start))
        self._thread = threading.Thread(target=self._run, name="KnobViewer-playback", daemon=True)
        self._thread.start()

    # -- public API -------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The bound TCP port."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """Address to open in a browser."""
        return f"http://{self.server.get_host()}:{self.port}/"

    @property
    def playing(self) -> bool:
        return self._playing

    @property
    def frame(self) -> int:
        """Index of the frame shown."""
        return self._t

    def play(self) -> None:
        """Start advancing one frame every ``dt / speed`` seconds (in the background)."""
        self._playing = True
        self.gui["play"].label = "Pause"

    def pause(self) -> None:
        self._playing = False
        self.gui["play"].label = "Play"

    def load(self, episode: int | Mapping[str, Any]) -> None:
        """Show an episode: an index into ``episodes`` or a new episode dict (appended)."""
        with self._lock:
            if isinstance(episode, Mapping):
                self.episodes.append(check_episode(episode))
                self.gui["episode"].options = self._labels()
                episode = len(self.episodes) - 1
            idx = int(episode)
            if not 0 <= idx < len(self.episodes):
                raise IndexError(f"episode {idx} out of range (have {len(self.episodes)})")
            self._index, self.episode = idx, self.episodes[idx]
            if self._knob != self.episode["knob"]:
                self._build_scene(self.episode["knob"])
            self.gui["time"].max = max(len(self.episode["obs"]) - 1, 1)
            self.gui["episode"].value = self._labels()[idx]
            self._t = -1
            self.show_frame(0)

    def show_frame(self, t: int) -> None:
        """Pose the knob and gripper and colour the cells as at step ``t`` (clamped)."""
        with self._lock:
            t = min(max(int(t), 0), len(self.episode["obs"]) - 1)
            if self.gui["time"].value != t:
                self.gui["time"].value = t  # the slider's callback renders
            else:
                self._render(t)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until ``stop()`` (for CLIs; notebooks never need it). True if stopped."""
        return self._closed.wait(timeout)

    def stop(self) -> None:
        """Stop playback, join its thread, shut the server down (idempotent)."""
        if self._closed.is_set():
            return
        self._closed.set()
        self._thread.join(timeout=5.0)
        self.server.stop()

    def __enter__(self) -> "KnobViewer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def __repr__(self) -> str:
        state = "stopped" if self._closed.is_set() else self.url
        return f"KnobViewer({len(self.episodes)} episodes, {state})"

    # -- internals --------------------------------------------------------------------------
    def _labels(self) -> list[str]:
        return [f"{i}: {ep['knob']} - {ep['outcome'] or '?'}" for i, ep in enumerate(self.episodes)]

    def _build_gui(self) -> dict[str, Any]:
        g = self.server.gui
        with g.add_folder("Playback"):
            gui = {"play": g.add_button("Play"),
                   "time": g.add_slider("Frame", min=0, max=1, step=1, initial_value=0),
                   "speed": g.add_slider("Speed", min=0.25, max=4.0, step=0.25, initial_value=1.0),
                   "loop": g.add_checkbox("Loop", initial_value=True),
                   "episode": g.add_dropdown("Episode", options=self._labels())}
        gui["info"] = g.add_markdown("")
        gui["play"].on_click(lambda _: self.pause() if self._playing else self.play())
        gui["time"].on_update(lambda e: self.show_frame(e.target.value))

        def on_episode(event: Any) -> None:
            idx = self._labels().index(event.target.value)
            if idx != self._index:
                self.load(idx)

        gui["episode"].on_update(on_episode)
        return gui

    def _build_scene(self, knob: str) -> None:
        scene = self.server.scene
        if "rig" in self.nodes:
            self.nodes["rig"].remove()
        rig = scene.add_frame("/rig", show_axes=False)
        scene.add_frame("/rig/panel", show_axes=False)
        c, d = _box((-70, -60, -40), (70, 60, 0))
        scene.add_box("/rig/panel/body", dimensions=d, color=(222, 222, 215), position=c)
        knob_frame = scene.add_frame("/rig/knob", show_axes=False)
        ticks = _add_knob(scene, "/rig/knob", knob)
        gripper = scene.add_frame("/rig/gripper", show_axes=False)
        cells = _add_gripper(scene, "/rig/gripper", knob, self._layout)
        lamp = scene.add_icosphere("/rig/panel/click_lamp", radius=4 * MM, color=(90, 90, 90),
                                   position=(-55 * MM, -45 * MM, 2 * MM))
        label = scene.add_label("/rig/label", "", position=(0, 0, (Z_TIP + LINK_DZ + 75) * MM),
                                anchor="bottom-center", font_screen_scale=1.2)
        self.nodes = {"rig": rig, "knob": knob_frame, "gripper": gripper, "cells": cells,
                      "ticks": ticks, "click_lamp": lamp, "label": label}
        self._knob = knob

    def _render(self, t: int) -> None:
        ep, n = self.episode, self.nodes
        n["knob"].wxyz = vtf.SO3.from_z_radians(float(ep["knob_angle"][t])).wxyz
        n["gripper"].wxyz = vtf.SO3.from_z_radians(float(ep["gripper_angle"][t])).wxyz
        for handle, rgb in zip(n["cells"], diverging_rgb(ep["obs"][t])):
            handle.color = tuple(int(c) for c in rgb)
        click = bool(ep["click"][t])
        n["click_lamp"].color = (255, 215, 0) if click else (90, 90, 90)
        deg = np.rad2deg(ep["knob_angle"][t])
        n["label"].text = f"{PHASES[ep['phase'][t]]}  {deg:+.0f} deg" + ("  CLICK" if click else "")
        self.gui["info"].content = self._info(t)
        self._t = t

    def _info(self, t: int) -> str:
        ep = self.episode
        T, clicks, q = len(ep["obs"]), np.flatnonzero(ep["click"]), ep["q_values"]
        at = ", ".join(str(c) for c in clicks[:8]) + (" ..." if len(clicks) > 8 else "")
        if q is None:
            q_text = "n/a"
        else:
            best = int(np.argmax(q[t]))
            q_text = " / ".join((f"**{p} {v:+.2f}**" if a == best else f"{p} {v:+.2f}")
                                for a, (p, v) in enumerate(zip(PHASES, q[t])))
        return "  \n".join([
            f"**{ep['knob']}**, episode {self._index}: frame {t} / {T - 1}, t = {t * ep['dt']:.2f} s",
            f"phase: **{PHASES[ep['phase'][t]]}**",
            f"click: {'**CLICK now**' if ep['click'][t] else 'no'} (frames: {at or 'none'})",
            f"Q: {q_text}",
            f"knob {np.rad2deg(ep['knob_angle'][t]):+.1f} deg, "
            f"gripper {np.rad2deg(ep['gripper_angle'][t]):+.1f} deg",
            f"outcome: **{ep['outcome'] or 'n/a'}**"])

    def _run(self) -> None:
        """Playback clock (background thread): one frame per ``dt / speed`` while playing."""
        while not self._closed.is_set():
            if not self._playing:
                self._closed.wait(0.05)
                continue
            period = self.episode["dt"] / max(float(self.gui["speed"].value), 1e-3)
            if self._closed.wait(period):
                break
            with self._lock:
                if not self._playing:
                    continue
                t = self._t + 1
                if t >= len(self.episode["obs"]):
                    if not self.gui["loop"].value:
                        self.pause()
                        continue
                    t = 0
                self.show_frame(t)


def serve(episodes: Any, port: int | None = None, block: bool = True, *, episode: int = 0,
          host: str = "127.0.0.1") -> KnobViewer:
    """Start a ``KnobViewer`` for the CLI (``haptic-click view``) and print its URL.

    Args:
        episodes: as for ``KnobViewer``.
        port: None or 0 picks a free port.
        block: wait until Ctrl-C, then stop the server (CLI only); False returns at once.
        episode: index shown first.

    Returns:
        The viewer (already stopped when ``block`` is True).
    """
    viewer = KnobViewer(episodes, host=host, port=port, start=episode)
    print(f"haptic-click viewer: {viewer.url}" + ("  (Ctrl-C to stop)" if block else ""), flush=True)
    if block:
        try:
            viewer.wait()
        except KeyboardInterrupt:
            pass
        finally:
            viewer.stop()
    return viewer


def _write_new(path: Path, data: bytes, overwrite: bool) -> None:
    """Write ``data`` to ``path`` atomically (temp file + rename); never clobber unless asked."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if overwrite:
            os.replace(tmp, path)
            return
        try:
            os.link(tmp, path)  # atomic and fails if the path appeared meanwhile
        except FileExistsError:
            raise FileExistsError(f"{path} exists; pass overwrite=True to replace it") from None
        except OSError:  # no hard links on this filesystem
            if path.exists():
                raise FileExistsError(f"{path} exists; pass overwrite=True to replace it") from None
            os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def record(episode: Mapping[str, Any], path: str | os.PathLike, fps: float = 20.0,
           overwrite: bool = False) -> Path:
    """Write an episode as an animated ``.viser`` recording (viser's scene serializer).

    The recording plays in real time (step ``t`` at ``t * dt`` seconds), sampled at ``fps``
    frames per second, and loops. See this module's docstring to play it on a static site.

    Args:
        episode: an episode dict (``check_episode``).
        path: output file, conventionally ``*.viser``; parent folders are created.
        fps: frames per second of the recording (20 = one frame per 50 ms step).
        overwrite: replace an existing file.

    Returns:
        The path written.

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    ep = check_episode(episode)
    T, dt = len(ep["obs"]), ep["dt"]
    with KnobViewer([ep], port=0) as viewer:
        serializer = viewer.server.get_scene_serializer()
        for k in range(max(1, int(round(T * dt * fps)))):
            viewer.show_frame(min(T - 1, int(np.floor(k / (fps * dt) + 1e-9))))
            serializer.insert_sleep(1.0 / fps)
        data = serializer.serialize()
    _write_new(path, data, overwrite)
    return path
