"""Plotly figures of the latent state: t-SNE paths, probes and the "clicked yet" probe along an episode.

Pure functions (data in, ``go.Figure`` out); re-exported by `figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from .style import FAILURE_COLOR, PHASES, REWARD_COLORS, SUCCESS_COLOR, TEMPLATE, add_cursor, add_phase_bands


def _ragged(values, lengths: Sequence[int]) -> list[np.ndarray]:
    if values is None:
        return [np.zeros(n, int) for n in lengths]
    return [np.asarray(v)[:n] for v, n in zip(values, lengths)]


def path_hover(i: int, n: int, phase=None, rewards=None, outcome: str | None = None) -> list[str]:
    """Hover text of the ``n`` points of path ``i``: episode, step, phase, label and outcome."""
    phase = np.zeros(n, int) if phase is None else np.asarray(phase)[:n]
    rewards = np.zeros(n, int) if rewards is None else np.asarray(rewards)[:n]
    tail = f"<br>outcome: {outcome}" if outcome else ""
    return [
        f"episode {i} · step {t}<br>phase {PHASES[int(phase[t])]} · label {int(rewards[t]):+d}{tail}" for t in range(n)
    ]


def tsne_figure(
    paths: Sequence[np.ndarray],
    success,
    rewards=None,
    highlight: int | None = None,
    title: str | None = None,
    phases=None,
    outcomes: Sequence[str] | None = None,
    axes: tuple[str, str] = ("t-SNE 1", "t-SNE 2"),
) -> go.Figure:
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
        fig.add_trace(
            go.Scatter(
                x=[None],
                y=[None],
                mode="lines",
                name=f"{group} paths",
                legendgroup=group,
                line=dict(color=color, width=2),
            )
        )
    for i, (p, ok) in enumerate(zip(paths, success)):
        group = "success" if ok else "failure"
        fig.add_trace(
            go.Scatter(
                x=p[:, 0],
                y=p[:, 1],
                mode="lines+markers",
                name=f"episode {i}",
                legendgroup=group,
                showlegend=False,
                customdata=steps[i],
                opacity=0.45,
                marker=dict(size=3),
                hovertext=hover[i],
                hoverinfo="text",
                line=dict(color=SUCCESS_COLOR if ok else FAILURE_COLOR, width=0.8),
            )
        )

    def points(pick) -> dict[str, Any]:
        rows = [(i, t) for i in range(len(paths)) for t in np.flatnonzero(pick(i))]
        return dict(
            x=[paths[i][t, 0] for i, t in rows],
            y=[paths[i][t, 1] for i, t in rows],
            customdata=np.array(rows, int).reshape(-1, 2),
            hovertext=[hover[i][t] for i, t in rows],
            hoverinfo="text",
        )

    if paths:
        fig.add_trace(
            go.Scatter(
                mode="markers",
                name="start",
                **points(lambda i: np.arange(lengths[i]) == 0),
                marker=dict(symbol="circle-open", size=7, color="#555555"),
            )
        )
    for r, symbol in ((1, "star"), (-1, "x")):
        fig.add_trace(
            go.Scatter(
                mode="markers",
                name=f"reward {r:+d}",
                **points(lambda i, r=r: rewards[i] == r),
                marker=dict(
                    symbol=symbol, size=8 if r > 0 else 6, color=REWARD_COLORS[r], line=dict(width=0.5, color="white")
                ),
            )
        )
    sel = paths[highlight] if highlight is not None else np.zeros((0, 2))
    fig.add_trace(
        go.Scatter(
            x=sel[:, 0],
            y=sel[:, 1],
            mode="lines+markers",
            name="selected",
            line=dict(color="#ffbf00", width=4),
            marker=dict(size=6),
            customdata=None if highlight is None else steps[highlight],
            hovertext=None if highlight is None else hover[highlight],
            hoverinfo="text",
        )
    )
    fig.update_layout(
        template=TEMPLATE,
        height=520,
        title=title or f"{axes[0][:-2]} of the inferred states",
        legend=dict(groupclick="togglegroup"),
        hovermode="closest",
        xaxis=dict(showticklabels=False, title=axes[0]),
        yaxis=dict(showticklabels=False, title=axes[1]),
    )
    return fig


def tsne_panels(panels: Mapping[str, Mapping[str, Any]], cols: int = 3) -> go.Figure:
    """Several `tsne_figure` panels side by side (e.g. one per knob).

    Args:
        panels: title -> ``{"paths": ..., "success": ..., "rewards": ...}``.
        cols: panels per row.

    Traces: those of `tsne_figure` per panel, with ``meta`` = the panel title.
    """
    rows = -(-len(panels) // cols)
    fig = make_subplots(rows=rows, cols=min(cols, len(panels)), subplot_titles=list(panels), horizontal_spacing=0.04)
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
    fig.update_layout(
        template=TEMPLATE,
        height=420 * rows + 80,
        title="t-SNE of the inferred states: success (blue) and failure (red) paths",
    )
    return fig


def probe_figure(
    scores: Mapping[str, Mapping[str, Mapping[str, float]]],
    targets: Mapping[str, str] | None = None,
    title: str | None = None,
) -> go.Figure:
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
            fig.add_trace(
                go.Bar(
                    name=f,
                    x=knobs,
                    y=y,
                    meta=target,
                    legendgroup=f,
                    showlegend=c == 1,
                    marker_color=palette[j % len(palette)],
                    hovertemplate=f"{f}: %{{y:.3f}}<extra>%{{x}}</extra>",
                ),
                row=1,
                col=c,
            )
    fig.update_layout(
        template=TEMPLATE, barmode="group", height=420, title=title or "Linear probes on held-out episodes"
    )
    return fig


def clicked_probe_figure(
    prob, dt: float = 0.05, phase=None, click_step: int = -1, cursor: int | None = None, title: str | None = None
) -> go.Figure:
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
    fig = go.Figure(
        go.Scatter(
            x=t,
            y=prob,
            mode="lines+markers",
            name="P(clicked yet)",
            line=dict(color=SUCCESS_COLOR, width=2),
            marker=dict(size=4),
            hovertemplate="t=%{x:.2f}s: P(clicked yet) %{y:.2f}<extra></extra>",
        )
    )
    if click_step >= 0:
        fig.add_trace(
            go.Scatter(
                x=t,
                y=(np.arange(len(prob)) >= click_step).astype(float),
                mode="lines",
                name="clicked yet (ground truth)",
                hoverinfo="skip",
                line=dict(color=FAILURE_COLOR, dash="dot", shape="hv"),
            )
        )
    if phase is not None:
        add_phase_bands(fig, phase, dt, legend=False)
    fig.add_hline(y=0.5, line=dict(color="#999999", width=1, dash="dash"))
    add_cursor(fig, None if cursor is None else cursor * dt)
    fig.update_layout(
        template=TEMPLATE,
        height=260,
        margin=dict(t=50, b=40),
        title=title or "linear probe on the state: has the click happened yet?",
        yaxis=dict(range=[-0.05, 1.05], title="probability"),
        xaxis_title="time (s)",
        legend=dict(orientation="h", y=1.02, x=1, xanchor="right", yanchor="bottom"),
    )
    return fig
