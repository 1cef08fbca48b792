"""Figures return the traces they promise; every app's callbacks work from Python; latent tools."""

from __future__ import annotations

from types import SimpleNamespace

import hashlib
import re
import shutil
import subprocess
import time
import ipywidgets
import numpy as np
import plotly.graph_objects as go
import plotly.io as pio
import pytest
import torch
from plotly.basewidget import BaseFigureWidget

import haptic_click as hc
from haptic_click import latent
from haptic_click.models import HapticPOMDP, LSTMPredictor
from haptic_click.sim import FAILURES, LAYOUT
from haptic_click.sim.stats import wilson_interval
from haptic_click.widgets import app_base, apps, episodes, explorer, figures, plotly_bundle
from haptic_click.widgets.style import pressure_colors, traces_named


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread():
    """Tiny models: one thread is as fast, and far faster when pytest -n 2 shares the cores."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def data():
    return {k: hc.load_standard("knobs-v2", knob=k) for k in hc.sim.KNOB_NAMES}


@pytest.fixture(scope="module")
def small(data):
    ds = data["stirrer"]
    return ds[np.r_[np.flatnonzero(ds.success)[:4], np.flatnonzero(~ds.success)[:4]]]


@pytest.fixture(scope="module")
def model():
    return HapticPOMDP(44, 3, latent_dim=4, hidden_dim=16, action_hidden_dim=4, seed=0).eval()


class QPolicy:
    """The chance plan, plus made-up Q-values that favour the action it takes."""

    def __init__(self, knob="stirrer", seed=1):
        self.ctrl = hc.sim.ChanceController(knob, seed=seed)

    def reset(self):
        self.ctrl.reset(1)
        self.last_q = None

    def act(self, obs):
        a = self.ctrl.act(obs)
        self.last_q = np.eye(3)[a][None] + 0.1 * float(np.mean(obs))
        return a


def names(fig):
    return [t.name for t in fig.data]


def shape(fig, name):
    return next(s for s in fig.layout.shapes if s.name == name)


# -- figures of the simulator and of episodes ------------------------------------


def test_setup_notebook_plotly_uses_the_offline_renderer():
    before = pio.renderers.default, pio.templates.default
    try:
        figures.setup_notebook_plotly()
        assert pio.renderers.default == "notebook"
        html = pio.renderers["notebook"].to_mimebundle(go.Figure(go.Scatter(y=[1, 2])).to_dict())["text/html"]
        assert "Plotly.newPlot" in html and "https://" not in html  # offline: nothing fetched
    finally:
        pio.renderers.default, pio.templates.default = before


def test_detent_torque_figure_traces_and_peak():
    fig = figures.detent_torque_figure(["stirrer", "fan"], n_episodes=2, seed=0)
    assert names(fig) == [
        "stirrer episode 0",
        "stirrer episode 1",
        "stirrer nominal",
        "fan episode 0",
        "fan episode 1",
        "fan nominal",
    ]
    nominal = traces_named(fig, "stirrer nominal")[0]
    assert max(nominal.y) == pytest.approx(1e3 * hc.sim.KNOBS["stirrer"].detent_peak_nm, rel=0.02)
    assert min(traces_named(fig, "fan nominal")[0].y) < 0  # the wells pull forward on their back side


def test_fingertip_figure_draws_44_cells_at_the_layout_positions():
    frame = np.linspace(-1, 1, 44)
    fig = figures.fingertip_figure(frame)
    assert names(fig) == ["finger 1", "finger 2"]
    np.testing.assert_allclose(fig.data[0].marker.color, frame[:22])
    np.testing.assert_allclose(fig.data[1].marker.color, frame[22:])
    cells = [s for s in fig.layout.shapes if s.name and s.name.startswith("cell ")]
    assert len(cells) == 44
    assert [s.fillcolor for s in cells] == pressure_colors(frame)
    g = figures.fingertip_geometry()
    pad = LAYOUT.pad
    np.testing.assert_allclose(g["u"][pad], LAYOUT.center[pad, 2])  # real across-pad positions
    np.testing.assert_allclose(g["v"][pad], LAYOUT.center[pad, 0])  # real along-finger positions
    boxes = [
        (g["u"][k] - g["w"][k] / 2, g["u"][k] + g["w"][k] / 2, g["v"][k] - g["h"][k] / 2, g["v"][k] + g["h"][k] / 2)
        for k in range(22)
    ]
    for i in range(22):  # no two cells of a finger overlap
        for j in range(i):
            a, b = boxes[i], boxes[j]
            overlap = min(a[1], b[1]) - max(a[0], b[0]), min(a[3], b[3]) - max(a[2], b[2])
            assert min(overlap) < 0.05, (i, j)  # the layout's rounding
    figures.update_fingertip_figure(fig, -frame)
    np.testing.assert_allclose(fig.data[0].marker.color, -frame[:22])
    assert shape(fig, "cell 0").fillcolor == pressure_colors(-frame)[0]
    layout_only = figures.fingertip_figure()
    assert names(layout_only) == ["finger 1", "finger 2"]


def test_tactile_figure_traces(data, model):
    ds = data["stirrer"]
    i = int(np.flatnonzero(ds.success & (ds.truth["click_step"] >= 0))[0])
    ep = episodes.episode_from_dataset(ds, i)
    fig = figures.tactile_figure(ds, i, cursor=5)
    n = set(names(fig))
    assert {
        "finger 1 pad",
        "finger 2 pad",
        "column asymmetry",
        "reward +1",
        "reward -1",
        "click",
        "cells",
        "knob angle",
        "gripper angle",
        "phase: hold",
        "phase: rotate",
    } <= n
    heat = traces_named(fig, "cells")[0]
    assert np.asarray(heat.z).shape == (44, ds.lengths[i])
    assert len(traces_named(fig, "reward +1")[0].x) == int((ep["rewards"] == 1).sum())
    assert traces_named(fig, "click")[0].x[0] == pytest.approx(ep["click_step"] * 0.05)
    cur = shape(fig, "cursor")
    assert cur.visible and cur.x0 == pytest.approx(0.25)
    np.testing.assert_allclose(traces_named(fig, "knob angle")[0].y, np.degrees(ep["knob_angle"]), rtol=1e-5)
    pred = np.full_like(ep["obs"], np.nan)
    pred[1:] = ep["obs"][:-1]
    fig = figures.tactile_figure(ep, prediction=pred, show_cells=False, show_truth=False)
    assert "predicted column asymmetry" in names(fig) and "cells" not in names(fig)
    assert np.isnan(traces_named(fig, "predicted finger 1 pad")[0].y[0])
    full = figures.tactile_figure(ep)  # the heatmap's cells and the finger boundary end with the data
    end = (len(ep["obs"]) - 1) * 0.05
    assert full.layout.xaxis.range[1] == pytest.approx(end + 0.025) and shape(full, "finger boundary").x1 == end


def test_cell_labels_stay_readable_on_dark_cells():
    frame = np.zeros(44)
    frame[10], frame[30] = 1.0, -1.0  # dark red, dark blue
    fig = figures.fingertip_figure(frame)
    colors = list(fig.data[0].textfont.color) + list(fig.data[1].textfont.color)
    assert colors[10] == colors[30] == "white" and colors[0] == "#222222"
    figures.update_fingertip_figure(fig, -frame)
    assert fig.data[0].textfont.color[10] == "white" and fig.data[0].textfont.color[0] == "#222222"


def test_failure_gallery_covers_every_outcome(data):
    found = figures.failure_examples(data)
    seen = {str(f) or "success" for ds in data.values() for f in ds.truth["failure"]}
    assert set(found) == seen and list(found)[0] == "success"
    assert list(found)[1:] == [f for f in FAILURES if f in seen]
    for mode, (knob, i) in found.items():
        assert (str(data[knob].truth["failure"][i]) or "success") == mode
    fig = figures.failure_gallery_figure(data)
    titles = [a.text for a in fig.layout.annotations]
    for mode, (knob, i) in found.items():
        assert f"{mode}: {knob} #{i}" in titles
    assert {t.meta for t in fig.data if t.name == "knob angle"} == set(found)
    deg_axes = [fig.layout[k] for k in fig.layout if k.startswith("yaxis") and fig.layout[k].overlaying]
    assert deg_axes and all(a.tickmode == "auto" and a.tickformat == ".0f" for a in deg_axes)  # whole degrees


def test_math_in_figure_text_is_plain():
    from haptic_click.widgets import control_figures

    sets = {"D_gt": dict(phase=np.array([0, 1]), a=np.array([1, 2]), r=np.array([0, 1]))}
    fig = control_figures.transition_mix_figure(sets)
    fig2 = control_figures.bellman_figure([0, 1], [0.5, 1], [0.4, 0.9])
    texts = [a.text for a in fig.layout.annotations] + [t.name for t in fig2.data] + [fig2.layout.xaxis.title.text]
    assert not any("_{" in t or "$" in t for t in texts), texts
    assert "a<sub>t+1</sub>" in texts[0]


def test_stop_timing_says_why_a_panel_is_empty():
    from haptic_click.widgets import control_figures

    fig = control_figures.stop_timing_figure(
        {
            "timer": dict(stop_step=[5, 6], click_step=[3, 2], success=[True, False]),
            "early": dict(stop_step=[5, 6], click_step=[-1, -1], success=[False, False]),
        }
    )
    empty = [a for a in fig.layout.annotations if a.name == "empty"]
    assert len(empty) == 1 and "stopped before any click" in empty[0].text and empty[0].yref == "y2 domain"


def test_normalisation_figure_shows_raw_and_normalised():
    ep = episodes.simulate_episode("stirrer", seed=3)
    assert ep["raw"].shape == ep["obs"].shape and ep["raw"].dtype.kind == "i"
    fig = figures.normalisation_figure(ep, cells=[7, 30])
    assert names(fig)[:4] == ["raw cell 7", "normalised cell 7", "raw cell 30", "normalised cell 30"]
    np.testing.assert_array_equal(fig.data[0].y, ep["raw"][:, 7])
    np.testing.assert_allclose(fig.data[1].y, ep["obs"][:, 7])
    with pytest.raises(ValueError, match="raw"):
        figures.normalisation_figure(episodes.episode_from_dataset(hc.load_standard(knob="fan"), 0))


# -- figures of models and results ---------------------------------------------------


def test_elbo_figure_from_a_real_history(small):
    from haptic_click.learn.train import ELBOConfig, train_elbo

    m = HapticPOMDP(44, 3, latent_dim=4, hidden_dim=16, action_hidden_dim=4, seed=0)
    history = train_elbo(m, small[:6], small[6:], ELBOConfig(epochs=2, batch_size=4), progress=False)
    fig = figures.elbo_figure(history)
    assert names(fig) == [f"{s} {k}" for k in ("loss", "obs_loglik", "reward_loglik", "kl") for s in ("train", "val")]
    np.testing.assert_allclose(traces_named(fig, "val loss")[0].y, history["val"]["loss"])
    lstm = figures.elbo_figure({"epoch": [1, 2], "train": {"pred_sse": [3.0, 2.0]}, "val": {}})
    assert names(lstm) == ["train pred_sse"]


def test_prediction_figure_shifts_predictions_to_the_time_they_predict():
    rng = np.random.default_rng(0)
    obs, mean, std = rng.normal(size=(20, 44)), rng.normal(size=(20, 44)), np.ones((20, 44))
    fig = figures.prediction_figure(obs, mean, std, horizon=5, cells=[3])
    assert names(fig) == ["cell 3 ±2σ", "cell 3 truth", "cell 3 predicted"]
    pred = traces_named(fig, "cell 3 predicted")[0]
    assert pred.x[0] == pytest.approx(0.25) and len(pred.x) == 15
    np.testing.assert_allclose(pred.y, mean[:15, 3])
    assert len(fig.data[0].x) == 30


def test_prediction_error_bars_and_table():
    res = {"ours": {1: (0.5, 0.1), 5: (0.7, 0.2)}, "chance": {"1": [1.0, 0.3], "5": [1.1, 0.3]}}
    bars = figures.prediction_error_bars(res)
    assert names(bars) == ["ours", "chance"] and list(bars.data[0].x) == ["t+1", "t+5"]
    assert list(bars.data[1].y) == [1.0, 1.1] and list(bars.data[0].error_y.array) == [0.1, 0.2]
    table = figures.prediction_error_table(res)
    assert isinstance(table.data[0], go.Table)
    assert table.data[0].cells.values[1][0] == "0.500 ± 0.100"


def test_tsne_figure_traces():
    rng = np.random.default_rng(0)
    paths = [rng.normal(size=(n, 2)) for n in (5, 7, 6)]
    rewards = [np.r_[np.zeros(4), 1], np.r_[np.zeros(5), -1, -1], np.zeros(6)]
    fig = figures.tsne_figure(paths, [True, False, True], rewards, highlight=1)
    assert names(fig) == [
        "success paths",
        "failure paths",
        "episode 0",
        "episode 1",
        "episode 2",
        "start",
        "reward +1",
        "reward -1",
        "selected",
    ]
    ep1 = traces_named(fig, "episode 1")[0]
    assert ep1.legendgroup == "failure" and set(np.asarray(ep1.customdata)[:, 0]) == {1}
    np.testing.assert_array_equal(np.asarray(ep1.customdata)[:, 1], np.arange(7))
    assert (
        ep1.hoverinfo == "text"
        and ep1.hovertext[5] == "episode 1 · step 5<br>phase hold · label -1<br>outcome: failure"
    )  # what the point is, not its t-SNE coordinates
    minus = traces_named(fig, "reward -1")[0]
    assert len(minus.x) == 2 and np.asarray(minus.customdata).tolist() == [[1, 5], [1, 6]]
    assert "step 6" in minus.hovertext[1] and "step 4" in traces_named(fig, "reward +1")[0].hovertext[0]
    assert fig.data[-1].hovertext[0].startswith("episode 1 · step 0")
    np.testing.assert_allclose(fig.data[-1].x, paths[1][:, 0])
    panels = figures.tsne_panels(
        {"a": dict(paths=paths, success=[1, 0, 1]), "b": dict(paths=paths, success=[1, 1, 0], rewards=rewards)}
    )
    assert {t.meta for t in panels.data} == {"a", "b"}


def test_q_values_figure_and_policy_episode():
    ep = episodes.policy_episode("stirrer", QPolicy(), seed=2)
    T = len(ep["obs"])
    assert ep["q_values"].shape == (T, 3) and np.isnan(ep["q_values"][-1]).all()
    assert ep["chosen"][-1] == -1
    np.testing.assert_array_equal(np.argmax(ep["q_values"][:-1], 1), ep["chosen"][:-1])
    fig = figures.q_values_figure(
        ep["q_values"], ep["phase"], ep["chosen"], knob_angle=ep["knob_angle"], click_step=ep["click_step"], cursor=3
    )
    assert {"Q(hold)", "Q(rotate)", "Q(stop)", "chosen", "executed phase", "chosen phase", "knob angle"} <= set(
        names(fig)
    )
    assert len(traces_named(fig, "chosen")[0].x) == T - 1
    np.testing.assert_allclose(traces_named(fig, "Q(stop)")[0].y, ep["q_values"][:, 2])
    assert shape(fig, "cursor").x0 == pytest.approx(0.15)


def test_success_rate_figure_uses_wilson_intervals():
    fig = figures.success_rate_figure(
        {
            "stirrer": {"chance": (35, 100), "ours": {"rate": 0.8, "ci95": [0.7, 0.87], "episodes": 100}},
            "fan": {"chance": (29, 100)},
        }
    )
    assert names(fig) == ["chance", "ours"]
    chance = fig.data[0]
    lo, hi = wilson_interval(35, 100)
    assert chance.y[0] == pytest.approx(0.35)
    assert chance.error_y.array[0] == pytest.approx(hi - 0.35)
    assert chance.error_y.arrayminus[0] == pytest.approx(0.35 - lo)
    assert np.isnan(fig.data[1].y[1])  # no "ours" entry for the fan


# -- latent paths, projection, probes ------------------------------------------------


def test_latent_paths_project_and_probe(small, model):
    paths = latent.latent_paths(model, small, batch_size=3)
    assert [len(p) for p in paths] == list(small.lengths) and paths[0].shape[1] == 4
    feats = model.features(small.to_batch([1])["obs"], small.to_batch([1])["actions"])[0].detach().numpy()
    np.testing.assert_allclose(paths[1], feats, rtol=1e-5, atol=1e-6)
    two = latent.project(paths, seed=0, max_iter=250)
    assert [p.shape for p in two] == [(n, 2) for n in small.lengths]
    np.testing.assert_allclose(latent.project(paths, seed=0, max_iter=250)[0], two[0])
    clicked = latent.clicked_state(small)
    x, ys, ep = latent.step_table(paths, small, {"angle": small.truth["knob_angle"], "clicked": clicked})
    assert x.shape == (small.lengths.sum(), 4) and ep.max() == len(small) - 1
    train, test = ep < 6, ep >= 6
    r2 = latent.probe_score(x[train], ys["angle"][train], x[test], ys["angle"][test])
    acc = latent.probe_score(x[train], ys["clicked"][train], x[test], ys["clicked"][test], "classification")
    assert np.isfinite(r2) and 0.0 <= acc <= 1.0
    near = latent.near_click(small, radius=2)
    cs = small.truth["click_step"]
    assert near.sum() == sum(min(c + 3, n) - max(c - 2, 0) for c, n in zip(cs, small.lengths) if c >= 0)
    assert not (near & ~small.mask).any()
    probe = latent.fit_probe(x[train], ys["clicked"][train], "classification")
    assert probe.score(x[test], ys["clicked"][test]) == pytest.approx(acc)
    assert np.isnan(latent.probe_score(x[train], ys["angle"][train], x[:0], ys["angle"][:0]))
    raw, _, _ = latent.step_table(small.obs, small, {})
    assert raw.shape == (small.lengths.sum(), 44)


def test_predict_with_uncertainty(small, model):
    b = small.to_batch([0, 1])
    mean, std = latent.predict_with_uncertainty(model, b["obs"], b["actions"], horizon=2, n_samples=8)
    assert mean.shape == std.shape == tuple(b["obs"].shape) and (std > 0).all()
    ref = model.predict(b["obs"], b["actions"], (2,))[2].detach().numpy()
    assert np.abs(mean - ref).mean() < 1.0  # sampled around the mean rollout
    lstm = LSTMPredictor(44, 3, hidden_dim=8)
    m2, s2 = latent.predict_with_uncertainty(lstm, b["obs"], b["actions"], horizon=1)
    assert s2 is None and m2.shape == mean.shape


# -- apps: drive the callbacks from Python ------------------------------------------


def test_tactile_scrubber(data):
    ds = data["stirrer"]
    app = apps.TactileScrubber(ds, episode=0)
    assert app.slider.max == ds.lengths[0] - 1
    app.slider.value = 7
    np.testing.assert_allclose(app.fig_fingertips.data[0].marker.color, ds.obs[0, 7, :22])
    np.testing.assert_allclose(app.fig_fingertips.data[1].marker.color, ds.obs[0, 7, 22:])
    assert shape(app.fig_signals, "cursor").x0 == pytest.approx(0.35)
    assert "t = 0.35 s" in app.info.value
    app.episode.value = 3
    assert app.slider.value == 0 and app.slider.max == ds.lengths[3] - 1
    heat = traces_named(app.fig_signals, "cells")[0]
    np.testing.assert_allclose(np.asarray(heat.z), ds.obs[3, : ds.lengths[3]].T)
    assert isinstance(app.widget, ipywidgets.VBox) and isinstance(app.static_figure(), go.Figure)


def explorer_parts(small, model):
    paths = [np.random.default_rng(i).normal(size=(n, 2)) for i, n in enumerate(small.lengths)]
    states = latent.latent_paths(model, small)
    x, y, _ = latent.step_table(states, small, {"clicked": latent.clicked_state(small)})
    return paths, states, latent.fit_probe(x, y["clicked"], "classification")


def test_latent_explorer(small, model):
    paths, states, probe = explorer_parts(small, model)
    app = apps.LatentExplorer(paths, small, model=model, states=states, probe=probe)
    np.testing.assert_allclose(traces_named(app.fig_map, "selected")[0].x, paths[0][:, 0])
    app.episode.value = 4
    np.testing.assert_allclose(traces_named(app.fig_map, "selected")[0].y, paths[4][:, 1])
    assert app.step.value == 0 and app.step.max == small.lengths[4] - 1
    assert "predicted finger 1 pad" in names(app.fig_signals)
    np.testing.assert_allclose(
        traces_named(app.fig_signals, "finger 1 pad")[0].y,
        episodes.summary_signals(small.obs[4, : small.lengths[4]])["finger 1 pad"],
    )
    # the time slider moves the marker on the path, the cursors, the frames and the probe together
    app.step.value = 9
    now = traces_named(app.fig_map, "now")[0]
    assert (now.x[0], now.y[0]) == pytest.approx(tuple(paths[4][9]))
    assert shape(app.fig_signals, "cursor").x0 == pytest.approx(0.45)
    assert shape(app.fig_probe, "cursor").x0 == pytest.approx(0.45)
    np.testing.assert_allclose(app.fig_frame.data[0].marker.color, small.obs[4, 9, :22])
    np.testing.assert_allclose(app.fig_predicted.data[1].marker.color, app.predictions(4)[9, 22:])
    p = probe.predict_proba(states[4])[:, 1]
    np.testing.assert_allclose(traces_named(app.fig_probe, "P(clicked yet)")[0].y, p)
    assert f"P(clicked yet) <b>{p[9]:.2f}</b>" in app.info.value and "step 9" in app.info.value
    # hover previews, a click selects at the step clicked (paths and reward markers alike)
    trace = traces_named(app.fig_map, "episode 6")[0]
    app._on_hover(trace, SimpleNamespace(point_inds=[2]), None)  # what a hover in the browser calls
    np.testing.assert_allclose(traces_named(app.fig_map, "preview")[0].x, paths[6][:, 0])
    assert "episode 6" in app.hover.value and "step 2" in app.hover.value and app.episode.value == 4
    app._on_click(trace, SimpleNamespace(point_inds=[2]), None)  # what a click in the browser calls
    assert app.episode.value == 6 and app.step.value == 2
    np.testing.assert_allclose(traces_named(app.fig_map, "selected")[0].x, paths[6][:, 0])
    minus = traces_named(app.fig_map, "reward -1")[0]
    i, t = np.asarray(minus.customdata)[0]
    app._on_click(minus, SimpleNamespace(point_inds=[0]), None)
    assert (app.episode.value, app.step.value) == (i, t) and small.rewards[i, t] == -1
    assert "label -1" in app.info.value
    # PCA, computed from the states in an instant; the selection and the step stay
    app.projection.value = "PCA"
    np.testing.assert_allclose(traces_named(app.fig_map, "selected")[0].x, app.projections["PCA"][i][:, 0])
    assert app.fig_map.layout.xaxis.title.text == "PC 1" and app.step.value == t
    plain = apps.LatentExplorer(paths, small)
    assert not any(n.startswith("predicted") for n in names(plain.fig_signals))
    assert plain.fig_probe is None and plain.fig_predicted is None and list(plain.projections) == ["t-SNE"]
    plain.step.value = 3
    np.testing.assert_allclose(plain.fig_frame.data[0].marker.color, small.obs[0, 3, :22])


def test_pca_paths_keep_the_paths_and_the_largest_spread():
    rng = np.random.default_rng(0)
    states = [rng.normal(size=(n, 5)) * [5, 2, 0.1, 0.1, 0.1] for n in (6, 9, 4)]
    out = explorer.pca_paths(states)
    assert [p.shape for p in out] == [(6, 2), (9, 2), (4, 2)]
    x = np.concatenate(states)
    var = np.concatenate(out).var(0)
    top2 = np.sort(np.linalg.eigvalsh(np.cov(x.T, bias=True)))[-2:].sum()
    assert var[0] >= var[1] and var.sum() == pytest.approx(top2)


def test_figure_widgets_follow_the_output_width(monkeypatch):
    monkeypatch.setattr(app_base, "RESIZE_AGAIN_S", None)  # the delayed answers: not in a unit test
    fig = app_base.figure_widget(go.Figure(go.Scatter(y=[1, 2]), layout=dict(width=700)), height=300)
    assert fig.layout.width is None and fig.layout.autosize and fig.layout.height == 300
    assert fig._config["responsive"]
    sent = []
    fig._send_relayout_msg = lambda data, source_view_id=None: sent.append(data)
    deltas = [{"uid": t.uid} for t in fig.data]
    fig._js2py_traceDeltas = {"trace_deltas": deltas, "trace_edit_id": 0}  # a view has drawn its first frame
    assert sent == [{"autosize": True}]
    fig._js2py_traceDeltas = {"trace_deltas": deltas, "trace_edit_id": 1}  # the view after an update
    assert sent == [{"autosize": True}]  # nothing more to do
    fig._js2py_traceDeltas = {"trace_deltas": deltas, "trace_edit_id": 1}  # a second view (displayed again)
    assert sent == [{"autosize": True}] * 2
    app_base.replace_figure(fig, go.Figure(go.Bar(y=[3]), layout=dict(width=500, height=200)))
    assert fig.layout.width is None and fig.layout.height == 200 and names(fig) == [None]
    stepper = apps.PolicyStepper("stirrer", QPolicy(), seed=2)
    assert stepper.fig.layout.width is None and stepper.fig._config["responsive"]


def test_a_first_frame_is_answered_again_after_each_delay(monkeypatch):
    monkeypatch.setattr(app_base, "RESIZE_AGAIN_S", (0.01, 0.05))
    fig = app_base.figure_widget(go.Figure(go.Scatter(y=[1, 2])))
    sent = []
    fig._send_relayout_msg = lambda data, source_view_id=None: sent.append(data)
    fig._js2py_traceDeltas = {"trace_deltas": [{"uid": t.uid} for t in fig.data], "trace_edit_id": 0}
    for _ in range(200):  # the timers' threads, up to 2 s
        if len(sent) == 3:
            break
        time.sleep(0.01)
    assert sent == [{"autosize": True}] * 3


def test_figure_widgets_load_plotly_once_per_page():
    fig = app_base.figure_widget(go.Figure(go.Scatter(y=[1, 2])))
    assert isinstance(fig, plotly_bundle.SharedBundleFigureWidget)
    assert isinstance(apps.PolicyStepper("stirrer", QPolicy(), seed=2).fig, plotly_bundle.SharedBundleFigureWidget)
    assert len(fig._esm.encode()) < 50_000  # each figure's own module: not plotly's 5 MB bundle
    source = fig._bundle_source
    assert source.code == str(BaseFigureWidget._esm) and len(source.code) > 1_000_000  # the bundle, once per kernel
    assert source.sha256 == hashlib.sha256(source.code.encode()).hexdigest()
    assert app_base.figure_widget()._bundle_source is source
    assert fig.get_state()["_bundle_source"] == f"IPY_MODEL_{source.model_id}"
    assert len(repr(source)) < 100
    # every change plotly's front end listens to waits for the bundle (its listeners, read from the bundle)
    listened = set(re.findall(r'model\.on\("change:(\w+)"', source.code))
    assert listened and listened <= set(plotly_bundle.MODEL_EVENTS)
    source.close()  # e.g. Widget.close_all(): the next figure brings a new one
    assert app_base.figure_widget()._bundle_source is not source


FRONT_END = r"""
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";

let release;  // the page's import of plotly's bundle, finished when the test says
globalThis[Symbol.for("haptic_click.plotly_bundles")] = new Map([["abc", new Promise((r) => (release = r))]]);
const plotly = () => {  // like plotly's: its model mirrors the messages in the data and layout
  let model;
  return {
    initialize(args) {
      model = args.model;
      model.on("change:_py2js_addTraces", () => {
        const msg = model.get("_py2js_addTraces");
        if (msg) model.get("_widget_data").push(...msg.trace_data);
      });
      model.on("change:_py2js_relayout", () => {
        const msg = model.get("_py2js_relayout");
        if (msg) Object.assign(model.get("_widget_layout"), msg.relayout_data);
      });
    },
    render({ el }) {
      el.drawn = structuredClone([model.get("_widget_data").map((t) => t.name), model.get("_widget_layout")]);
    },
  };
};
function kernelModel(state) {  // a model as the widget manager makes it; set() is a message from the kernel
  const on = new Map();
  return {
    get: (name) => state[name],
    set(name, value) {
      state[name] = value;
      for (const f of on.get(`change:${name}`) ?? []) f();
    },
    save_changes() {},
    send() {},
    on: (event, f) => on.set(event, [...(on.get(event) ?? []), f]),
    off: (event, f) => on.set(event, (on.get(event) ?? []).filter((g) => g !== f)),
    widget_manager: {
      async get_model(id) {
        assert.equal(id, "src");
        return { get: (name) => ({ sha256: "abc", code: "" })[name] };
      },
    },
  };
}
const observers = [];  // the page's ResizeObserver: the test calls back as the layout would
globalThis.ResizeObserver = class {
  constructor(callback) {
    Object.assign(this, { callback, watched: [], connected: true });
    observers.push(this);
  }
  observe(el) { this.watched.push(el); }
  disconnect() { this.connected = false; }
};
function laidOut(width) {  // an element of that width with a plotly graph inside that counts its refits
  const graph = { refits: 0, _responsiveChartHandler() { this.refits += 1; } };
  const el = { width, getBoundingClientRect() { return { width: this.width }; } };
  el.querySelector = (selector) => (selector === ".js-plotly-plot" ? graph : null);
  return [el, graph];
}
const esm = readFileSync(process.argv[2], "utf8");
const widget = (await import("data:text/javascript;base64," + Buffer.from(esm).toString("base64"))).default;
const empty = { _py2js_addTraces: null, _py2js_relayout: null, _bundle_source: "IPY_MODEL_src" };
const model = kernelModel({ ...empty, _widget_data: [{ name: "a" }], _widget_layout: { height: 300 } });
const figure = widget();
figure.initialize({ model });
// before the bundle is in: a trace added, the figure displayed (its whole data sent again), a relayout
model.set("_py2js_addTraces", { trace_data: [{ name: "b" }] });
model.set("_py2js_addTraces", null);
model.set("_widget_data", [{ name: "a" }, { name: "b" }]);
model.set("_py2js_relayout", { relayout_data: { autosize: true } });
model.set("_py2js_relayout", null);
const [el, graph] = laidOut(0);  // not laid out yet: no width
const rendering = figure.render({ model, el, signal: new AbortController().signal });
await new Promise((r) => setTimeout(r, 20));
assert.equal(el.drawn, undefined, "a view was drawn before plotly's bundle was in");
release({ default: plotly });
await rendering;
assert.deepEqual(el.drawn, [["a", "b"], { height: 300, autosize: true }]);
model.set("_py2js_relayout", { relayout_data: { height: 200 } });  // now straight to plotly's model
assert.equal(model.get("_widget_layout").height, 200);
const second = widget(), other = kernelModel({ ...empty, _widget_data: [{ name: "c" }], _widget_layout: {} });
second.initialize({ model: other });  // the bundle is in: no second import
const [el2] = laidOut(500);
const cleanup = await second.render({ model: other, el: el2 });
assert.deepEqual(el2.drawn, [["c"], {}]);
// each view watches its own element: a new width (not 0, not the same again) refits its graph
const [watcher] = observers.filter((o) => o.watched.includes(el));
assert.equal(observers.length, 2);
watcher.callback();
assert.equal(graph.refits, 0, "refitted at width 0");
el.width = 953;
watcher.callback(), watcher.callback();
assert.equal(graph.refits, 1);
el.width = 700;
watcher.callback();
assert.equal(graph.refits, 2);
// a view laid out before plotly has drawn its graph: that width is fitted once the graph is there
const third = widget(), another = kernelModel({ ...empty, _widget_data: [], _widget_layout: {} });
third.initialize({ model: another });
const [el3, graph3] = laidOut(640);
const handler = graph3._responsiveChartHandler;
delete graph3._responsiveChartHandler;
await third.render({ model: another, el: el3 });
observers.find((o) => o.watched.includes(el3)).callback();
await new Promise((r) => setTimeout(r, 300));
assert.equal(graph3.refits, 0);
graph3._responsiveChartHandler = handler;
await new Promise((r) => setTimeout(r, 600));
assert.equal(graph3.refits, 1, "a graph drawn after its view was laid out was never fitted");
cleanup();
assert.equal(observers.find((o) => o.watched.includes(el2)).connected, false, "the view's cleanup keeps it");
console.log("ok");
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node to run the figures' ES module")
def test_figure_module_hands_the_kernels_messages_to_plotly_in_order(tmp_path):
    """Changes that reach a figure before plotly's bundle is in are replayed on the model as it was then."""
    esm = tmp_path / "figure.mjs"
    esm.write_text(plotly_bundle.ESM)
    harness = tmp_path / "harness.mjs"
    harness.write_text(FRONT_END)
    run = subprocess.run(["node", str(harness), str(esm)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr


def test_cursor_stays_inside_each_panel():
    ep = episodes.policy_episode("stirrer", QPolicy(), seed=2)
    fig = figures.q_values_figure(ep["q_values"], ep["phase"], ep["chosen"], knob_angle=ep["knob_angle"], cursor=3)
    cursors = [s for s in fig.layout.shapes if s.name == "cursor"]
    assert [(s.xref, s.yref) for s in cursors] == [("x", "y domain"), ("x2", "y2 domain"), ("x3", "y3 domain")]
    from haptic_click.widgets.style import move_cursor

    move_cursor(fig, 0.5)
    assert {s.x0 for s in fig.layout.shapes if s.name == "cursor"} == {0.5}


def test_policy_stepper():
    app = apps.PolicyStepper("stirrer", QPolicy(), seed=2)
    ep = app.episode
    np.testing.assert_allclose(traces_named(app.fig, "Q(rotate)")[0].y, ep["q_values"][:, 1])
    app.slider.value = 5
    assert shape(app.fig, "cursor").x0 == pytest.approx(0.25)
    assert f"next: <b>{episodes.PHASES[ep['chosen'][5]]}</b>" in app.info.value
    app.next.click()
    assert app.slider.value == 6
    app.prev.click(), app.prev.click()
    assert app.slider.value == 4
    app.seed.value = 11
    app.run.click()
    assert app.slider.value == 0 and app.episode is not ep
    assert len(traces_named(app.fig, "knob angle")[0].y) == len(app.episode["obs"])
    chance = apps.PolicyStepper("stirrer", hc.sim.ChanceController("stirrer", seed=0), seed=1)
    assert chance.episode["q_values"] is None and "no Q-values" in chance.info.value


def test_knob_lab():
    app = apps.KnobLab("stirrer", seed=0)
    before = np.array(traces_named(app.fig, "knob angle")[0].y)
    app.detent.value = 4 * app.detent.value  # a much stiffer click
    assert app.spec.detent_peak_nm == pytest.approx(4 * hc.sim.KNOBS["stirrer"].detent_peak_nm)
    after = np.array(traces_named(app.fig, "knob angle")[0].y)
    assert len(before) != len(after) or not np.allclose(before, after)
    peak = max(traces_named(app.fig_detent, "stirrer nominal")[0].y)
    assert peak == pytest.approx(app.detent.value, rel=0.02)
    app.grasp.value = 3.0
    assert app.spec.grasp_force_n == (3.0, 3.0) and app.episode["outcome"] in app.info.value
    fan = apps.KnobLab("fan")
    fan.click_angle.value = 12.0
    assert fan.spec.capture_deg == 12.0 and fan.spec.click_start_deg == 0.0


def test_policy_stepper_with_a_latent_q_policy(model):
    from haptic_click.control.policy import LatentQPolicy
    from haptic_click.learn.qlearn import QNetwork

    with torch.random.fork_rng():
        torch.manual_seed(0)
        q = QNetwork(model.feature_dim)
    app = apps.PolicyStepper("fan", LatentQPolicy(model, q, hold_steps=3), seed=0, max_steps=30)
    ep = app.episode
    assert ep["q_values"].shape == (len(ep["obs"]), 3) and np.isfinite(ep["q_values"][:-1]).all()
    assert set(ep["chosen"][:-1]) <= {0, 1, 2} and (ep["chosen"][:3] == 0).all()
    app.slider.value = 2
    assert "Q = hold" in app.info.value


def test_tactile_scrubber_on_episode_dicts():
    eps = [episodes.simulate_episode("speaker", seed=s) for s in (0, 1)]
    app = apps.TactileScrubber(eps, episode=1)
    app.slider.value = 3
    np.testing.assert_allclose(app.fig_fingertips.data[1].marker.color, eps[1]["obs"][3, 22:])
    app.episode.value = 0
    assert app.slider.max == len(eps[0]["obs"]) - 1
