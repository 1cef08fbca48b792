"""The viser viewer, without a browser: scene nodes, slider-driven frames, playback, recordings.

Each test talks to a real server on a free port of 127.0.0.1; GUI inputs are
driven by setting their ``.value`` from Python, which runs the same callbacks a
browser would. Episodes are synthetic (hold, rotate, click, stop).
"""

from __future__ import annotations

import socket
import time
import urllib.request
from types import SimpleNamespace

import numpy as np
import pytest

viser = pytest.importorskip("viser")
vtf = pytest.importorskip("viser.transforms")
zstandard = pytest.importorskip("zstandard")
msgspec = pytest.importorskip("msgspec")

from haptic_click.cli.view import episodes_for_cli  # noqa: E402
from haptic_click.widgets import viewer as hv  # noqa: E402
from haptic_click.widgets.viewer_scene import N_CELLS  # noqa: E402


def synthetic_episode(knob: str = "fan", n_steps: int = 60, seed: int = 0) -> dict:
    """Hold, rotate 60 deg (clicking two thirds of the way), stop: a sixth, two thirds, a sixth."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps)
    phase = np.where(t < n_steps // 6, 0, np.where(t < n_steps - n_steps // 6, 1, 2))
    grip = np.cumsum(np.where(phase == 1, np.deg2rad(60.0) / (phase == 1).sum(), 0.0))
    knob_angle = grip - 0.03 * (phase == 1)
    click = np.zeros(n_steps, bool)
    click[[2 * n_steps // 3, 2 * n_steps // 3 + 1]] = True
    obs = np.clip(
        0.4 * np.sin(t[:, None] / 7.0 + np.arange(2 * N_CELLS)[None] / 5.0) * (phase[:, None] > 0)
        + rng.normal(0, 0.01, (n_steps, 2 * N_CELLS)),
        -1,
        1,
    )
    q = np.stack([np.zeros(n_steps), 0.5 - t / n_steps, -0.5 + t / n_steps], 1)
    return {
        "knob": knob,
        "obs": obs,
        "phase": phase,
        "knob_angle": knob_angle,
        "gripper_angle": grip,
        "click": click,
        "q_values": q,
        "outcome": "success",
        "dt": 0.05,
    }


@pytest.fixture(scope="module")
def viewer():
    with hv.KnobViewer([synthetic_episode("fan"), synthetic_episode("stirrer", 40, seed=1)], port=0) as v:
        yield v


def _port_is_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def test_server_on_free_localhost_port(viewer):
    assert viewer.port > 0 and viewer.server.get_host() == "127.0.0.1"
    assert viewer.url == f"http://127.0.0.1:{viewer.port}/"
    with urllib.request.urlopen(viewer.url, timeout=5) as r:  # the web client is served
        assert r.status == 200 and b"<html" in r.read(2000).lower()


def test_scene_nodes_exist_in_real_layout(viewer):
    viewer.load(0)
    nodes = viewer.nodes
    for key in ("rig", "knob", "gripper", "cells", "ticks", "click_lamp", "label"):
        assert key in nodes
    cells = nodes["cells"]
    assert len(cells) == 2 * N_CELLS and len({c.name for c in cells}) == 2 * N_CELLS
    assert len(nodes["ticks"]) == 3  # fan wells at 0, 45, 90 deg
    layout = hv.load_fingertip_layout()
    pos1 = np.array([c.position for c in cells[:N_CELLS]])
    pos2 = np.array([c.position for c in cells[N_CELLS:]])
    # Finger 1 follows the CSV (mm -> m, pushed 0.4 mm out along the normal) ...
    np.testing.assert_allclose(pos1[:, 0], layout["center"][:, 0] * 1e-3, atol=5e-4)
    np.testing.assert_allclose(pos1[7:, 1], -15.4e-3, atol=1e-6)  # pad cells face -y
    # ... finger 2 is finger 1 mirrored in y and z.
    np.testing.assert_allclose(pos2, pos1 * np.array([1.0, -1.0, -1.0]), atol=1e-9)


def test_time_slider_rotates_knob_and_recolours_cells(viewer):
    viewer.pause()
    viewer.load(0)
    ep = viewer.episode
    viewer.gui["time"].value = 0
    assert viewer.frame == 0
    wxyz0 = np.array(viewer.nodes["knob"].wxyz, copy=True)
    colors0 = np.array([c.color for c in viewer.nodes["cells"]])
    np.testing.assert_array_equal(colors0, hv.diverging_rgb(ep["obs"][0]))

    viewer.gui["time"].value = 45
    assert viewer.frame == 45
    wxyz = np.array(viewer.nodes["knob"].wxyz)
    assert not np.allclose(wxyz, wxyz0)
    np.testing.assert_allclose(wxyz, vtf.SO3.from_z_radians(ep["knob_angle"][45]).wxyz, atol=1e-9)
    np.testing.assert_allclose(
        viewer.nodes["gripper"].wxyz, vtf.SO3.from_z_radians(ep["gripper_angle"][45]).wxyz, atol=1e-9
    )
    colors = np.array([c.color for c in viewer.nodes["cells"]])
    np.testing.assert_array_equal(colors, hv.diverging_rgb(ep["obs"][45]))
    assert (colors != colors0).any()
    assert "rotate" in viewer.gui["info"].content and "Q:" in viewer.gui["info"].content

    viewer.show_frame(10_000)  # clamped to the last step, slider follows
    assert viewer.frame == len(ep["obs"]) - 1 == viewer.gui["time"].value


def test_playback_runs_in_background(viewer):
    viewer.load(0)
    start = time.monotonic()
    viewer.play()
    assert time.monotonic() - start < 0.5  # play() returns at once
    deadline = time.monotonic() + 3.0
    while viewer.frame < 3 and time.monotonic() < deadline:
        time.sleep(0.02)
    viewer.pause()
    assert viewer.frame >= 3 and not viewer.playing
    assert viewer.gui["play"].label == "Play"


def test_episode_dropdown_switches_knob(viewer):
    viewer.pause()
    viewer.gui["episode"].value = viewer.gui["episode"].options[1]
    assert viewer.episode["knob"] == "stirrer" and len(viewer.nodes["ticks"]) == 1
    assert viewer.gui["time"].max == 39 and viewer.frame == 0
    viewer.load(synthetic_episode("speaker", 20))  # a new dict is appended and shown
    assert len(viewer.episodes) == 3 and len(viewer.gui["episode"].options) == 3
    assert viewer.episode["knob"] == "speaker"


def test_stop_frees_port_and_joins_thread():
    v = hv.KnobViewer(synthetic_episode("speaker", 20), port=None)
    port = v.port
    assert not _port_is_free(port)
    v.play()
    v.stop()
    v.stop()  # idempotent
    assert not v._thread.is_alive()
    assert _port_is_free(port)


def test_refuses_wildcard_host():
    with pytest.raises(ValueError, match="127.0.0.1"):
        hv.KnobViewer(host="0.0.0.0")


def test_serve_without_blocking():
    v = hv.serve([synthetic_episode("fan", 20)], port=None, block=False)
    try:
        assert v.port > 0 and not v.wait(0)
    finally:
        v.stop()
    assert v.wait(0)


def test_check_episode_names_the_bad_field():
    ep = synthetic_episode()
    with pytest.raises(ValueError, match="knob"):
        hv.check_episode({**ep, "knob": "door"})
    with pytest.raises(ValueError, match="obs"):
        hv.check_episode({**ep, "obs": ep["obs"][:, :40]})
    with pytest.raises(ValueError, match="knob_angle"):
        hv.check_episode({**ep, "knob_angle": np.full(len(ep["obs"]), np.nan)})
    with pytest.raises(ValueError, match="phase"):
        hv.check_episode({**ep, "phase": ep["phase"] + 3})
    q = ep["q_values"].copy()
    q[-1] = np.nan  # a step without a decision is fine ...
    assert np.isnan(hv.check_episode({**ep, "q_values": q})["q_values"][-1]).all()
    q[0] = np.inf  # ... an infinite value is not
    with pytest.raises(ValueError, match="q_values"):
        hv.check_episode({**ep, "q_values": q})


def test_episode_from_dataset_trims_to_length():
    a, b = synthetic_episode("fan", 30), synthetic_episode("fan", 20, seed=2)
    pad = lambda x, T: np.concatenate([x, np.zeros((T - len(x),) + x.shape[1:], x.dtype)])  # noqa: E731
    ds = SimpleNamespace(
        obs=np.stack([a["obs"], pad(b["obs"], 30)]).astype(np.float32),
        actions=np.stack([a["phase"], pad(b["phase"], 30)]),
        lengths=np.array([30, 20]),
        success=np.array([True, False]),
        meta={"knob": "fan", "seed": 0},
        truth={k: np.stack([a[k], pad(b[k], 30)]) for k in ("knob_angle", "gripper_angle", "click")}
        | {"failure": np.array(["", "slip"])},
    )
    ep = hv.episode_from_dataset(ds, 1)
    assert ep["knob"] == "fan" and ep["obs"].shape == (20, 44) and ep["outcome"] == "slip"
    np.testing.assert_array_equal(ep["phase"], b["phase"])
    np.testing.assert_array_equal(ep["click"], b["click"])
    assert hv.episode_from_dataset(ds, 0)["outcome"] == "success"


def _decode_viser(data: bytes) -> dict:
    """Undo viser's recording format: u64 size + zstd(u64 length + msgpack + buffers)."""
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=int.from_bytes(data[:8], "little"))
    n = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + n])


def test_record_writes_animation_and_refuses_overwrite(tmp_path):
    ep = synthetic_episode("fan", 30)
    path = hv.record(ep, tmp_path / "rec" / "fan.viser")
    data = path.read_bytes()
    assert len(data) > 1000
    rec = _decode_viser(data)
    assert rec["durationSeconds"] == pytest.approx(30 * 0.05)
    knob_turns = [t for t, m in rec["messages"] if m["type"] == "SetOrientationMessage" and m["name"] == "/rig/knob"]
    assert len(knob_turns) > 10 and max(knob_turns) > 1.0  # animated across the episode
    assert any(m["type"] == "SetCameraPositionMessage" for _, m in rec["messages"])

    with pytest.raises(FileExistsError):
        hv.record(ep, path)
    assert path.read_bytes() == data
    hv.record(synthetic_episode("stirrer", 10), path, overwrite=True)
    assert path.read_bytes() != data
    assert sorted(p.name for p in path.parent.iterdir()) == ["fan.viser"]  # no temp files left


def test_episodes_for_cli_from_the_standard_dataset():
    import haptic_click as hc

    eps = episodes_for_cli("fan", episode=2, n=3)
    assert [e["name"] for e in eps] == ["fan #2", "fan #3", "fan #4"]
    ref = hv.episode_from_dataset(hc.load_standard("knobs-v2", "fan"), 2)
    np.testing.assert_array_equal(eps[0]["obs"], ref["obs"])
    with pytest.raises(ValueError, match="episode"):
        episodes_for_cli("fan", episode=10_000)


def test_episodes_for_cli_under_a_policy_of_a_run(tmp_path):
    torch = pytest.importorskip("torch")
    from haptic_click.models.pomdp import HapticPOMDP
    from haptic_click.learn.qlearn import QNetwork, save_q
    from haptic_click.learn.train import save_checkpoint

    torch.manual_seed(0)
    model = HapticPOMDP(44, 3, latent_dim=4, hidden_dim=16, seed=0)  # untrained is enough here
    folder = tmp_path / "seed_0" / "fan"  # the layout `reproduce` writes
    save_checkpoint(model, folder / "ours.pt")
    q = QNetwork(model.feature_dim, 3, hidden=8)
    with torch.no_grad():  # a policy that stops as soon as it may: short episodes
        q.net[2].weight.zero_()
        q.net[2].bias.copy_(torch.tensor([0.0, 0.0, 1.0]))
    save_q(q, folder / "q_ours.pt")
    (folder / "policies.json").write_text('{"ours": {"model": "ours.pt", "q": "q_ours.pt", "hold_steps": 2}}')
    eps = episodes_for_cli("fan", run=tmp_path, episode=1, n=2)
    assert [e["name"] for e in eps] == ["fan #1 ours", "fan #2 ours"]
    for ep in eps:
        assert ep["q_values"].shape == (len(ep["obs"]), 3) and np.isfinite(ep["q_values"]).all()


def test_the_old_homes_of_widgets_names_warn_and_hand_out_the_new_object():
    import importlib
    import warnings

    from haptic_click.widgets import _moved

    assert _moved.NAMES
    for (old, name), where in sorted(_moved.NAMES.items()):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            value = getattr(importlib.import_module(old), name)
        assert value is getattr(importlib.import_module(where), name), (old, name)
        assert [(w.category, w.filename) for w in caught] == [(DeprecationWarning, __file__)], (old, name)
        assert f"{where}.{name}" in str(caught[0].message)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        hv.nope  # noqa: B018
