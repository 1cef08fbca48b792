"""`KnobViewer`: the live viser scene of a gripper turning a knob, with playback controls (see ``viewer.py``)."""

from __future__ import annotations

import contextlib
import io
import os
import socket
import threading
from typing import Any, Mapping

import numpy as np
import viser
import viser.transforms as vtf

from haptic_click.sim import PHASES

from .episode_schema import as_episodes, check_episode
from .viewer_scene import add_rig, diverging_rgb, load_fingertip_layout


class KnobViewer:
    """Live viser scene of a gripper turning a knob, with playback controls.

    Never blocks: the server and the playback clock run on background threads;
    ``stop()`` (or leaving a ``with`` block) ends both and frees the port.

    Args:
        episodes: None (a still gripper), an episode dict (``check_episode``), a list of
            them, or a HapticDataset (every row, via ``episode_from_dataset``).
        host: address to bind; 127.0.0.1 by default. Wildcards (0.0.0.0, ::) are refused:
            to view from another machine use ``ssh -L PORT:127.0.0.1:PORT``.
        port: 0 or None picks a free port; a port given must be free (1..65535).
        start: index of the episode shown first.
        verbose: let viser print its banner.

    Attributes:
        server: the ``viser.ViserServer``.
        nodes: scene handles: ``"knob"``, ``"gripper"`` (frames; ``.wxyz``), ``"cells"``
            (44 boxes, obs order; ``.color``), ``"label"``, ``"click_lamp"``, ``"ticks"``, ``"rig"``.
        gui: GUI handles: ``"play"``, ``"time"``, ``"speed"``, ``"loop"``, ``"episode"``, ``"info"``.
        episodes: the checked episode dicts; ``episode`` is the one shown.
    """

    def __init__(
        self,
        episodes: Any = None,
        host: str = "127.0.0.1",
        port: int | None = None,
        *,
        start: int = 0,
        verbose: bool = False,
    ) -> None:
        if host in ("0.0.0.0", "::", ""):
            raise ValueError(f"host={host!r}: bind one address (127.0.0.1); use ssh -L to view from another machine")
        port = check_port(port, host)
        self.episodes = as_episodes(episodes)
        if not 0 <= int(start) < len(self.episodes):
            raise IndexError(f"start={start}: have {len(self.episodes)} episodes")
        self._layout = load_fingertip_layout()
        self._lock = threading.RLock()
        self._closed = threading.Event()
        self._playing, self._t, self._index, self._knob = False, -1, -1, None
        self._verbose = verbose
        self.nodes: dict[str, Any] = {}
        with self._quiet():
            self.server = viser.ViserServer(host=host, port=int(port or 0), verbose=verbose)
        try:
            camera = self.server.initial_camera  # 3/4 view from the front right, 30 deg fov
            camera.position, camera.look_at = (0.26, -0.27, 0.24), (0.0, 0.0, 0.045)
            camera.up, camera.fov = (0.0, 0.0, 1.0), np.deg2rad(30.0)
            self.gui = self._build_gui()
            self.load(int(start))
        except BaseException:
            with self._quiet():
                self.server.stop()
            raise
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
        with self._lock:
            if self._t >= len(self.episode["obs"]) - 1:
                self.show_frame(0)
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
        with self._quiet():
            self.server.stop()

    def __enter__(self) -> "KnobViewer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def __repr__(self) -> str:
        state = "stopped" if self._closed.is_set() else self.url
        return f"KnobViewer({len(self.episodes)} episodes, {state})"

    # -- internals --------------------------------------------------------------------------
    def _quiet(self) -> Any:
        """Swallow viser's banner and "Server stopped" unless ``verbose``."""
        return contextlib.nullcontext() if self._verbose else contextlib.redirect_stdout(io.StringIO())

    def _labels(self) -> list[str]:
        return [f"{i}: {ep['name'] or ep['knob']} - {ep['outcome'] or '?'}" for i, ep in enumerate(self.episodes)]

    def _build_gui(self) -> dict[str, Any]:
        g = self.server.gui
        with g.add_folder("Playback"):
            gui = {
                "play": g.add_button("Play"),
                "time": g.add_slider("Frame", min=0, max=1, step=1, initial_value=0),
                "speed": g.add_slider("Speed", min=0.25, max=4.0, step=0.25, initial_value=1.0),
                "loop": g.add_checkbox("Loop", initial_value=True),
                "episode": g.add_dropdown("Episode", options=self._labels()),
            }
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
        if "rig" in self.nodes:
            self.nodes["rig"].remove()
        self.nodes = add_rig(self.server.scene, knob, self._layout)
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
        if q is None or np.isnan(q[t]).any():
            q_text = "n/a"
        else:
            best = int(np.argmax(q[t]))
            q_text = " / ".join(
                (f"**{p} {v:+.2f}**" if a == best else f"{p} {v:+.2f}") for a, (p, v) in enumerate(zip(PHASES, q[t]))
            )
        return "  \n".join(
            [
                f"**{ep['knob']}**, episode {self._index}: frame {t} / {T - 1}, t = {t * ep['dt']:.2f} s",
                f"phase: **{PHASES[ep['phase'][t]]}**",
                f"click: {'**CLICK now**' if ep['click'][t] else 'no'} (frames: {at or 'none'})",
                f"Q: {q_text}",
                f"knob {np.rad2deg(ep['knob_angle'][t]):+.1f} deg, "
                f"gripper {np.rad2deg(ep['gripper_angle'][t]):+.1f} deg",
                f"outcome: **{ep['outcome'] or 'n/a'}**",
            ]
        )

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


def check_port(port: int | None, host: str = "127.0.0.1") -> int:
    """Validate a TCP port for the viewer; 0 or None = any free port.

    viser moves on to the next free port when the one asked for is busy; asking
    for a port means that port, so a busy one is an error here instead.

    Raises:
        ValueError: not an integer in 0..65535.
        OSError: the port is busy on ``host``.
    """
    if port is None:
        return 0
    if isinstance(port, bool) or not isinstance(port, (int, np.integer)) or not 0 <= int(port) <= 65535:
        raise ValueError(f"port must be an integer in 1..65535 (0 or None: any free port), got {port!r}")
    port = int(port)
    if port:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT is free; a listener is not
            try:
                probe.bind((host, port))
            except OSError as err:
                raise OSError(
                    err.errno,
                    f"port {port} on {host} is busy ({os.strerror(err.errno or 0)}); "
                    "choose another, or omit --port for any free port",
                ) from None
    return port
