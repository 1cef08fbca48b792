"""3D viewer: a PR2-style gripper turns a detent knob, its 2 x 22 taxels coloured by pressure.

Built on viser. Everything is drawn from primitives inside one frame, ``/rig``:
its z axis is the knob axis (out of the appliance panel, which is the plane
z = 0) and its unit is the metre. Two child frames move: ``/rig/knob`` turns by
``knob_angle`` and ``/rig/gripper`` by ``gripper_angle``, both about +z (their
difference is slip and finger compliance). Each fingertip carries its 22 cells
in the PR2 driver's layout (``haptic_click/sim/pr2_fingertip_layout.csv``);
cell ``k`` of finger 1 is ``obs[:, k]`` and of finger 2 is ``obs[:, 22 + k]``.

An *episode* is the dict of ``widgets/episode_schema.py`` (``check_episode`` documents the
keys the viewer reads); the geometry lives in ``viewer_scene``. ``KnobViewer``
(``knob_viewer.py``) plays episodes live in a browser without ever blocking the caller;
``serve`` starts one for ``haptic-click view``; ``record`` writes one as a ``.viser``
file that plays with no Python at all.

Playing a ``.viser`` recording on a static site (no Python server)::

    # 1. write the recording (Python, once)
    from haptic_click.widgets.viewer import record
    record(episode, "site/recordings/fan.viser")
    # 2. copy viser's prebuilt web client (a single index.html that ships with
    #    viser; no node, no network). Use the viser version that wrote the
    #    recording. The flag is --out-dir (viser 1.1.1), the folder must not
    #    exist yet, and --no-cached would rebuild from source with node: never needed.
    viser-build-client --out-dir site/viser-client
    # 3. serve the folder with any static http server, e.g.
    cd site && python -m http.server 8000 --bind 127.0.0.1
    # 4. open; the page fetch()es playbackPath, relative to its own URL
    http://127.0.0.1:8000/viser-client/?playbackPath=../recordings/fan.viser

The stock client loops the recording and draws its own pause button, time
scrubber and speed menu (spacebar pauses). Optional URL parameters:
``&darkMode``, ``&initialCameraPosition=x,y,z``, ``&initialCameraLookAt=x,y,z``
(the recording already carries this viewer's camera). To embed it in a page,
e.g. ``site/viewer/index.html``, use
``<iframe src="../viser-client/?playbackPath=../recordings/fan.viser"
width="100%" height="480"></iframe>``: ``src`` is relative to the embedding
page, ``playbackPath`` to ``viser-client/``. With mkdocs, put ``viser-client/``
and ``recordings/`` under ``docs/`` (non-Markdown files are copied as they
are). It must be served over http(s): from ``file://`` the fetch fails. GUI
panels are never recorded, so phase, angle and click are also shown in the
scene (a label and a lamp that lights yellow at a click).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from haptic_click.store.fileio import atomic_write_bytes

from ._moved import moved_from
from .episode_schema import check_episode, episode_from_dataset, rest_episode
from .knob_viewer import KnobViewer, check_port
from .viewer_scene import diverging_rgb, load_fingertip_layout

__all__ = [
    "KnobViewer",
    "check_port",
    "serve",
    "record",
    "check_episode",
    "episode_from_dataset",
    "rest_episode",
    "diverging_rgb",
    "load_fingertip_layout",
]


def serve(
    episodes: Any, port: int | None = None, block: bool = True, *, episode: int = 0, host: str = "127.0.0.1"
) -> KnobViewer:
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


def record(episode: Mapping[str, Any], path: str | os.PathLike, fps: float = 20.0, overwrite: bool = False) -> Path:
    """Write an episode as an animated ``.viser`` recording (viser's scene serializer).

    The recording plays in real time (step ``t`` at ``t * dt`` seconds), sampled at ``fps``
    frames per second, and loops. See this module's docstring to play it on a static site.

    Args:
        episode: an episode dict (``check_episode``).
        path: output file, parent folders created. ``*.viser``: the recording, for the
            static recipe above. ``*.html``: one self-contained page (viser's client with
            the recording inlined, about 0.8 MB more) that needs no client build, e.g. for
            an ``<iframe src=...>``.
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
        html = path.suffix.lower() in (".html", ".htm")
        data = serializer.as_html().encode() if html else serializer.serialize()
    atomic_write_bytes(path, data, overwrite)
    return path


__getattr__ = moved_from(__name__)  # `episodes_for_cli` moved to the command line (one release)
