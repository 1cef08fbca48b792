"""Plotly figures of models and results: ELBO terms, predictions, errors, t-SNE, Q-values, success.

Pure functions (data in, ``go.Figure`` out); re-exported by `figures`.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from haptic_click.sim.stats import wilson_interval

from .style import (ACTION_COLORS, FAILURE_COLOR, MODEL_COLORS, PHASES, REWARD_COLORS, SUCCESS_COLOR,
                    TEMPLATE, add_cursor, add_phase_bands, vline_trace)

ELBO_TERMS = {"loss": "loss (negative ELBO objective)", "obs_loglik": "observation log-likelihood",
              "reward_loglik": "reward log-likelihood", "kl": "KL (initial + transition)"}
"""Default panels of `elbo_figure`: history key -> title (nats per step)."""


def elbo_figure(history: Mapping[str, Any], terms: Sequence[str] | None = None) -> go.Figure:
    """Terms of the training objective per epoch, from the history ``train_elbo`` returns.

    One panel per term; traces ``"train <term>"`` (solid) and, with
    validation data, ``"val <term>"`` (dashed). The best validation epoch
    is marked with a vertical line shape. Values are per valid step (nats).

    Args:
        history: ``{"epoch": [...], "train": {term: [...]}, "val": {term: [...]}, "best_epoch": ...}``.
        terms: history keys to draw (default: loss, obs_loglik, reward_loglik
            and kl, those present; a baseline's own terms otherwise).
    """
    train, val = history.get("train", {}), history.get("val", {})
    if terms is None:
        terms = [k for k in ELBO_TERMS if k in train] or [k for k in train if k != "grad_norm"]
    terms = list(terms)
    if not terms:
        raise ValueError("the history has no terms to draw (was the model trained?)")
    epochs = list(history.get("epoch") or range(1, len(train[terms[0]]) + 1))
    cols = 2 if len(terms) > 1 else 1
    rows = -(-len(terms) // cols)
    fig = make_subplots(rows=rows, cols=cols, subplot_titles=[ELBO_TERMS.get(k, k) for k in terms],
                        vertical_spacing=0.15, horizontal_spacing=0.1)
    for j, key in enumerate(terms):
        r, c = j // cols + 1, j % cols + 1
        for split, data, dash in (("train", train, "solid"), ("val", val, "dash")):
            if key in data:
                fig.add_trace(go.Scatter(x=epochs, y=data[key], mode="lines+markers", name=f"{split} {key}",
                                         line=dict(dash=dash, color="#1f77b4" if split == "train"
                                                   else "#ff7f0e"),
                                         marker=dict(size=4)), row=r, col=c)
        if history.get("best_epoch"):
            fig.add_vline(x=history["best_epoch"], line_dash="dot", line_color="#2ca02c", row=r, col=c)
        fig.update_xaxes(title_text="epoch", row=r, col=c)
    fig.update_layout(template=TEMPLATE, height=280 * rows + 100,
                      title="ELBO terms over training (nats per step; green: best validation epoch)")
    return fig


def prediction_figure(obs, mean, std=None, horizon: int = 1, cells: Sequence[int] | None = None,
                      dt: float = 0.05, phase=None, title: str | None = None) -> go.Figure:
    """Predicted against recorded readings of a few cells, with ±2σ bands.

    ``mean[t]`` (and ``std[t]``) predict ``obs[t + horizon]`` (as
    ``Representation.predict`` returns them); they are drawn at the time they
    predict. One row per cell; traces ``"cell <k> truth"``, ``"cell <k>
    predicted"`` and, with ``std``, ``"cell <k> ±2σ"`` (a filled band).

    Args:
        obs: ``[T, D]`` recorded frames of one episode.
        mean: ``[T, D]`` predicted means.
        std: ``[T, D]`` predictive stds, or None.
        horizon: steps ahead ``h >= 0``.
        cells: cells to draw (default: the 4 with the largest variance).
        dt: control period (s).
        phase: ``[T]`` executed phases, to shade (optional).
        title: figure title.
    """
    obs, mean = np.asarray(obs, float), np.asarray(mean, float)
    if mean.shape != obs.shape or (std is not None and np.shape(std) != obs.shape):
        raise ValueError(f"obs, mean and std must share the shape {obs.shape}")
    T, h = obs.shape[0], int(horizon)
    cells = [int(k) for k in (np.argsort(-obs.var(0))[:4] if cells is None else cells)]
    t = np.arange(T) * dt
    tp = (np.arange(T - h) + h) * dt
    fig = make_subplots(rows=len(cells), cols=1, shared_xaxes=True, vertical_spacing=0.04,
                        subplot_titles=[f"cell {k}" for k in cells])
    for r, k in enumerate(cells, 1):
        m = mean[: T - h, k]
        if std is not None:
            s = 2 * np.asarray(std, float)[: T - h, k]
            band_x, band_y = np.concatenate([tp, tp[::-1]]), np.concatenate([m + s, (m - s)[::-1]])
            fig.add_trace(go.Scatter(x=band_x, y=band_y,
                                     fill="toself", mode="lines", line=dict(width=0), name=f"cell {k} ±2σ",
                                     fillcolor="rgba(255,127,14,0.25)", legendgroup="band",
                                     showlegend=r == 1, hoverinfo="skip"), row=r, col=1)
        fig.add_trace(go.Scatter(x=t, y=obs[:, k], mode="lines", name=f"cell {k} truth",
                                 line=dict(color="black", width=1.5), legendgroup="truth",
                                 showlegend=r == 1), row=r, col=1)
        fig.add_trace(go.Scatter(x=tp, y=m, mode="lines", name=f"cell {k} predicted",
                                 line=dict(color="#ff7f0e", width=1.5), legendgroup="pred",
                                 showlegend=r == 1), row=r, col=1)
    if phase is not None:
        add_phase_bands(fig, phase, dt, rows=range(1, len(cells) + 1))
    fig.update_xaxes(title_text="time (s)", row=len(cells), col=1)
    fig.update_layout(template=TEMPLATE, height=170 * len(cells) + 120,
                      title=title or f"{h}-step predictions against the recording (band: ±2σ)")
    return fig


def _error_rows(results: Mapping[str, Mapping[Any, Sequence[float]]]):
    models = list(results)
    horizons = sorted({int(h) for r in results.values() for h in r})
    get = lambda m, h: results[m].get(h, results[m].get(str(h), (np.nan, np.nan)))  # noqa: E731
    return models, horizons, get


def prediction_error_bars(results: Mapping[str, Mapping[Any, Sequence[float]]],
                          title: str | None = None) -> go.Figure:
    """Mean L2 prediction error per horizon, one bar trace per model, error bars = std.

    Args:
        results: ``{model: {h: (mean, std)}}`` (what ``evaluate.prediction_error``
            returns per model; ``h`` may be an int or a string as in results.json).
        title: figure title.

    Traces: one ``go.Bar`` per model, named by the model, ``x`` = ``"t+<h>"``.
    """
    models, horizons, get = _error_rows(results)
    fig = go.Figure()
    for m in models:
        fig.add_trace(go.Bar(name=m, x=[f"t+{h}" for h in horizons], y=[get(m, h)[0] for h in horizons],
                             error_y=dict(type="data", array=[get(m, h)[1] for h in horizons]),
                             marker_color=MODEL_COLORS.get(m)))
    fig.update_layout(template=TEMPLATE, barmode="group", yaxis_title="L2 error over the 44 values",
                      yaxis_rangemode="tozero",
                      xaxis_title="prediction horizon",
                      title=title or "Multi-step prediction error (Table I, left)")
    return fig


def prediction_error_table(results: Mapping[str, Mapping[Any, Sequence[float]]],
                           title: str | None = None) -> go.Figure:
    """The same numbers as a table: one ``go.Table`` trace, rows = models, ``"mean ± std"`` cells."""
    models, horizons, get = _error_rows(results)
    cells = [models] + [[f"{get(m, h)[0]:.3f} ± {get(m, h)[1]:.3f}" for m in models] for h in horizons]
    fig = go.Figure(go.Table(header=dict(values=["model"] + [f"t+{h}" for h in horizons], align="left"),
                             cells=dict(values=cells, align="left"), name="prediction error"))
    fig.update_layout(template=TEMPLATE, height=120 + 30 * len(models), margin=dict(t=50, b=10),
                      title=title or "Prediction error (L2, mean ± std)")
    return fig


def _ragged(values, lengths: Sequence[int]) -> list[np.ndarray]:
    if values is None:
        return [np.zeros(n, int) for n in lengths]
    return [np.asarray(v)[:n] for v, n in zip(values, lengths)]


def path_hover(i: int, n: int, phase=None, rewards=None, outcome: str | None = None) -> list[str]:
    """Hover text of the ``n`` points of path ``i``: episode, step, phase, label and outcome."""
    phase = np.zeros(n, int) if phase is None else np.asarray(phase)[:n]
    rewards = np.zeros(n, int) if rewards is None else np.asarray(rewards)[:n]
    tail = f"<br>outcome: {outcome}" if outcome else ""
    return [f"episode {i} · step {t}<br>phase {PHASES[int(phase[t])]} · label {int(rewards[t]):+d}{tail}"
            for t in range(n)]


def tsne_figure(paths: Sequence[np.ndarray], success, rewards=None, highlight: int | None = None,
                title: str | None = None, phases=None, outcomes: Sequence[str] | None = None,
                axes: tuple[str, str] = ("t-SNE 1", "t-SNE 2")) -> go.Figure:
    """2-D projected latent paths: successes blue, failures red, reward frames marked (Fig. 5).

    Traces: ``"success paths"`` and ``"failure paths"`` (legend entries; a
    click on one toggles its group); one per path, named ``"episode <i>"``
    (``customdata`` = ``[i, step]`` at every point, ``legendgroup``
    ``"success"`` or ``"failure"``); ``"start"`` (first frame of every path);
    ``"reward +1"`` and ``"reward -1"`` (the frames with those labels); ``"selected"``
    (the path ``highlight``, drawn thick; empty when None) — always last.
    Every point but the legend entries has ``customdata`` ``[episode, step]``
    and hover text (`path_hover`): episode, step, phase, label and outcome,
    never the projection's coordinates.

    Args:
        paths: ``N`` arrays ``[T_i, 2]`` (e.g. ``haptic_click.latent.project``).
        success: ``[N]`` bools.
        rewards: ``N`` arrays ``[T_i]`` (or padded ``[N, T]``) of labels, or None.
        highlight: index of a path to emphasise.
        title: figure title.
        phases: ``N`` arrays ``[T_i]`` (or padded) of executed phases, for the hover text.
        outcomes: ``N`` outcomes (``"success"`` or a failure reason), for the hover text.
        axes: the axes' titles (the projection's name).
    """
    paths = [np.asarray(p, float) for p in paths]
    success = np.asarray(success, bool)
    if len(success) != len(paths):
        raise ValueError(f"{len(paths)} paths but {len(success)} success flags")
    lengths = [len(p) for p in paths]
    rewards, phases = _ragged(rewards, lengths), _ragged(phases, lengths)
    outcomes = [("success" if ok else "failure") for ok in success] if outcomes is None else list(outcomes)
    hover = [path_hover(i, n, phases[i], rewards[i], outcomes[i]) for i, n in enumerate(lengths)]
    steps = [np.column_stack([np.full(n, i), np.arange(n)]) for i, n in enumerate(lengths)]
    fig = go.Figure()
    for group, color in (("success", SUCCESS_COLOR), ("failure", FAILURE_COLOR)):
        fig.add_trace(go.Scatter(x=[None], y=[None], mode="lines", name=f"{group} paths",
                                 legendgroup=group, line=dict(color=color, width=2)))
    for i, (p, ok) in enumerate(zip(paths, success)):
        group = "success" if ok else "failure"
        fig.add_trace(go.Scatter(x=p[:, 0], y=p[:, 1], mode="lines+markers", name=f"episode {i}",
                                 legendgroup=group, showlegend=False, customdata=steps[i],
                                 opacity=0.45, marker=dict(size=3), hovertext=hover[i], hoverinfo="text",
                                 line=dict(color=SUCCESS_COLOR if ok else FAILURE_COLOR, width=0.8)))

    def points(pick) -> dict[str, Any]:
        rows = [(i, t) for i in range(len(paths)) for t in np.flatnonzero(pick(i))]
        return dict(x=[paths[i][t, 0] for i, t in rows], y=[paths[i][t, 1] for i, t in rows],
                    customdata=np.array(rows, int).reshape(-1, 2), hovertext=[hover[i][t] for i, t in rows],
                    hoverinfo="text")

    if paths:
        fig.add_trace(go.Scatter(mode="markers", name="start", **points(lambda i: np.arange(lengths[i]) == 0),
                                 marker=dict(symbol="circle-open", size=7, color="#555555")))
    for r, symbol in ((1, "star"), (-1, "x")):
        fig.add_trace(go.Scatter(mode="markers", name=f"reward {r:+d}", **points(lambda i, r=r: rewards[i] == r),
                                 marker=dict(symbol=symbol, size=8 if r > 0 else 6, color=REWARD_COLORS[r],
                                             line=dict(width=0.5, color="white"))))
    sel = paths[highlight] if highlight is not None else np.zeros((0, 2))
    fig.add_trace(go.Scatter(x=sel[:, 0], y=sel[:, 1], mode="lines+markers", name="selected",
                             line=dict(color="#ffbf00", width=4), marker=dict(size=6),
                             customdata=None if highlight is None else steps[highlight],
                             hovertext=None if highlight is None else hover[highlight], hoverinfo="text"))
    fig.update_layout(template=TEMPLATE, height=520, title=title or f"{axes[0][:-2]} of the inferred states",
                      legend=dict(groupclick="togglegroup"), hovermode="closest",
                      xaxis=dict(showticklabels=False, title=axes[0]),
                      yaxis=dict(showticklabels=False, title=axes[1]))
    return fig


def tsne_panels(panels: Mapping[str, Mapping[str, Any]], cols: int = 3) -> go.Figure:
    """Several `tsne_figure` panels side by side (e.g. one per knob).

    Args:
        panels: title -> ``{"paths": ..., "success": ..., "rewards": ...}``.
        cols: panels per row.

    Traces: those of `tsne_figure` per panel, with ``meta`` = the panel title.
    """
    rows = -(-len(panels) // cols)
    fig = make_subplots(rows=rows, cols=min(cols, len(panels)), subplot_titles=list(panels),
                        horizontal_spacing=0.04)
    for k, (name, p) in enumerate(panels.items()):
        sub = tsne_figure(p["paths"], p["success"], p.get("rewards"))
        for tr in sub.data:
            if tr.name == "selected":
                continue
            tr.meta = name
            tr.showlegend = bool(tr.showlegend is not False and k == 0)
            fig.add_trace(tr, row=k // cols + 1, col=k % cols + 1)
    fig.update_xaxes(showticklabels=False)
    fig.update_yaxes(showticklabels=False)
    fig.update_layout(template=TEMPLATE, height=420 * rows + 80,
                      title="t-SNE of the inferred states: success (blue) and failure (red) paths")
    return fig


def q_values_figure(q_values, phase=None, chosen=None, dt: float = 0.05, knob_angle=None,
                    click_step: int = -1, cursor: int | None = None, title: str | None = None) -> go.Figure:
    """Q-values along one sequence, the chosen and executed phases, and (optionally) the knob angle.

    Rows: (1) ``"Q(hold)"``, ``"Q(rotate)"``, ``"Q(stop)"`` (``q_values[t]``
    scores ``a_{t+1}`` from ``s_t``) and ``"chosen"`` markers on the chosen
    action's Q; (2) ``"executed phase"`` and ``"chosen phase"`` (0/1/2);
    (3) with ``knob_angle``, ``"knob angle"`` (degrees, ground truth) and a
    ``"click"`` line. Shape ``"cursor"`` marks step ``cursor``.

    Args:
        q_values: ``[T, 3]`` (NaN rows where there is no decision), or None.
        phase: ``[T]`` executed phases.
        chosen: ``[T]`` the phase asked for at each step (-1: no decision).
        dt: control period (s).
        knob_angle: ``[T]`` ground-truth knob travel (rad).
        click_step: step of the click (-1: none).
        cursor: step index of the time cursor.
        title: figure title.
    """
    if q_values is None and phase is None:
        raise ValueError("q_values_figure needs q_values or phase")
    T = len(q_values) if q_values is not None else len(phase)
    t = np.arange(T) * dt
    names = ["Q-values"] + (["phase"] if phase is not None or chosen is not None else []) + (
        ["knob angle (ground truth)"] if knob_angle is not None else [])
    fig = make_subplots(rows=len(names), cols=1, shared_xaxes=True, vertical_spacing=0.07,
                        subplot_titles=names, row_heights=[0.5] + [0.25] * (len(names) - 1))
    if q_values is not None:
        q = np.asarray(q_values, float)
        for a in range(q.shape[1]):
            fig.add_trace(go.Scatter(x=t, y=q[:, a], mode="lines+markers", name=f"Q({PHASES[a]})",
                                     line=dict(color=ACTION_COLORS[a]), marker=dict(size=4)), row=1, col=1)
        if chosen is not None:
            c = np.asarray(chosen, int)
            ok = np.flatnonzero(c >= 0)
            fig.add_trace(go.Scatter(x=t[ok], y=q[ok, c[ok]], mode="markers", name="chosen",
                                     marker=dict(symbol="circle-open", size=11, color="black")), row=1, col=1)
    else:
        fig.add_annotation(text="this policy has no Q-values", showarrow=False, x=0.5, y=0.5,
                           xref="x domain", yref="y domain")
    row = 2
    if phase is not None or chosen is not None:
        if phase is not None:
            fig.add_trace(go.Scatter(x=t, y=np.asarray(phase), name="executed phase", mode="lines",
                                     line=dict(shape="hv", color="black")), row=row, col=1)
        if chosen is not None:
            y = np.asarray(chosen, float)
            y[y < 0] = np.nan  # -1: no decision (the last row)
            fig.add_trace(go.Scatter(x=t, y=y, name="chosen phase", mode="markers",
                                     marker=dict(color="#ff7f0e", size=7)), row=row, col=1)
        fig.update_yaxes(tickvals=[0, 1, 2], ticktext=list(PHASES), range=[-0.3, 2.3], row=row, col=1)
        row += 1
    if knob_angle is not None:
        deg = np.degrees(np.asarray(knob_angle, float))
        fig.add_trace(go.Scatter(x=t, y=deg, mode="lines", name="knob angle", line=dict(color="#333333")),
                      row=row, col=1)
        if click_step >= 0:
            fig.add_trace(vline_trace(click_step * dt, float(deg.min()), float(deg.max()), "click",
                                      color=FAILURE_COLOR), row=row, col=1)
        fig.update_yaxes(title_text="deg", row=row, col=1)
    if phase is not None:
        add_phase_bands(fig, phase, dt, rows=range(1, len(names) + 1))
    add_cursor(fig, None if cursor is None else cursor * dt)
    fig.update_xaxes(title_text="time (s)", row=len(names), col=1)
    fig.update_layout(template=TEMPLATE, height=250 + 170 * len(names),
                      title=title or "Q-values along the episode")
    return fig


def _rate(value) -> tuple[float, float, float, int]:
    if isinstance(value, Mapping):
        lo, hi = value["ci95"]
        return float(value["rate"]), float(lo), float(hi), int(value.get("episodes", 0))
    k, n = value
    lo, hi = wilson_interval(int(k), int(n))
    return k / n, lo, hi, int(n)


def success_rate_figure(results: Mapping[str, Mapping[str, Any]], title: str | None = None) -> go.Figure:
    """Closed-loop success rates with 95 % Wilson intervals, grouped by knob.

    Args:
        results: ``{knob: {model: entry}}`` with ``entry`` either the
            results.json form ``{"rate": r, "ci95": [lo, hi], "episodes": n}``
            or a ``(successes, episodes)`` pair (the interval is computed).
        title: figure title.

    Traces: one ``go.Bar`` per model, named by the model, ``x`` = knobs,
    asymmetric ``error_y`` = the Wilson interval.
    """
    knobs = list(results)
    models = list(dict.fromkeys(m for k in knobs for m in results[k]))
    fig = go.Figure()
    for m in models:
        vals = [(_rate(results[k][m]) if m in results[k] else (np.nan, np.nan, np.nan, 0)) for k in knobs]
        rate = np.array([v[0] for v in vals])
        fig.add_trace(go.Bar(name=m, x=knobs, y=rate, marker_color=MODEL_COLORS.get(m),
                             customdata=[[v[1], v[2], v[3]] for v in vals],
                             error_y=dict(type="data", symmetric=False, array=[v[2] - v[0] for v in vals],
                                          arrayminus=[v[0] - v[1] for v in vals]),
                             hovertemplate=f"{m}: %{{y:.1%}} [%{{customdata[0]:.1%}}, %{{customdata[1]:.1%}}]"
                                           " of %{customdata[2]} episodes<extra></extra>"))
    fig.update_layout(template=TEMPLATE, barmode="group", yaxis=dict(title="success rate", tickformat=".0%",
                                                                     range=[0, 1.05]),
                      title=title or "Closed-loop success (95 % Wilson intervals)")
    return fig


def probe_figure(scores: Mapping[str, Mapping[str, Mapping[str, float]]],
                 targets: Mapping[str, str] | None = None, title: str | None = None) -> go.Figure:
    """Held-out scores of linear probes, one panel per target, bars per feature set, grouped by knob.

    Args:
        scores: ``{knob: {features: {target: score}}}``, e.g.
            ``{"fan": {"latent": {"knob angle": 0.9}, "raw o_t": {"knob angle": 0.4}}}``.
        targets: target -> panel title (default: the targets found, as they are).
        title: figure title.

    Traces: one ``go.Bar`` per (target, feature set), named ``"<features>"``
    with ``meta`` = the target; ``x`` = knobs.
    """
    knobs = list(scores)
    feats = list(dict.fromkeys(f for k in knobs for f in scores[k]))
    found = list(dict.fromkeys(t for k in knobs for f in scores[k] for t in scores[k][f]))
    targets = dict(targets) if targets is not None else {t: t for t in found}
    fig = make_subplots(rows=1, cols=len(targets), subplot_titles=list(targets.values()))
    palette = ["#1f5fbf", "#9e9e9e", "#ff7f0e", "#2ca02c"]
    for c, target in enumerate(targets, 1):
        for j, f in enumerate(feats):
            y = [scores[k].get(f, {}).get(target, np.nan) for k in knobs]
            fig.add_trace(go.Bar(name=f, x=knobs, y=y, meta=target, legendgroup=f, showlegend=c == 1,
                                 marker_color=palette[j % len(palette)],
                                 hovertemplate=f"{f}: %{{y:.3f}}<extra>%{{x}}</extra>"), row=1, col=c)
    fig.update_layout(template=TEMPLATE, barmode="group", height=420,
                      title=title or "Linear probes on held-out episodes")
    return fig


def clicked_probe_figure(prob, dt: float = 0.05, phase=None, click_step: int = -1, cursor: int | None = None,
                         title: str | None = None) -> go.Figure:
    """A linear probe's P(clicked yet | s_t) along one episode, against the simulator's click.

    Traces: ``"P(clicked yet)"`` (the probe, 0-1) and, when the episode
    clicked, ``"clicked yet (ground truth)"`` (0 before the click, 1 from it,
    dotted). Phases shaded; shape ``"cursor"`` at step ``cursor``.

    Args:
        prob: ``[T]`` probabilities (e.g. ``predict_proba`` of ``latent.fit_probe``).
        dt: control period (s).
        phase: ``[T]`` executed phases, to shade.
        click_step: the simulator's click step (-1: none).
        cursor: step index of the time cursor.
        title: figure title.
    """
    prob = np.asarray(prob, float)
    t = np.arange(len(prob)) * dt
    fig = go.Figure(go.Scatter(x=t, y=prob, mode="lines+markers", name="P(clicked yet)",
                               line=dict(color=SUCCESS_COLOR, width=2), marker=dict(size=4),
                               hovertemplate="t=%{x:.2f}s: P(clicked yet) %{y:.2f}<extra></extra>"))
    if click_step >= 0:
        fig.add_trace(go.Scatter(x=t, y=(np.arange(len(prob)) >= click_step).astype(float), mode="lines",
                                 name="clicked yet (ground truth)", hoverinfo="skip",
                                 line=dict(color=FAILURE_COLOR, dash="dot", shape="hv")))
    if phase is not None:
        add_phase_bands(fig, phase, dt, legend=False)
    fig.add_hline(y=0.5, line=dict(color="#999999", width=1, dash="dash"))
    add_cursor(fig, None if cursor is None else cursor * dt)
    fig.update_layout(template=TEMPLATE, height=260, margin=dict(t=50, b=40),
                      title=title or "linear probe on the state: has the click happened yet?",
                      yaxis=dict(range=[-0.05, 1.05], title="probability"), xaxis_title="time (s)",
                      legend=dict(orientation="h", y=1.02, x=1, xanchor="right", yanchor="bottom"))
    return fig
