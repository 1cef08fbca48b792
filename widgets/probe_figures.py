"""Plotly figures of linear probes of the latent state: held-out scores, and "clicked yet" along an episode.

Pure functions (data in, ``go.Figure`` out); re-exported by `figures`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from .style import FAILURE_COLOR, SUCCESS_COLOR, TEMPLATE, add_cursor, add_phase_bands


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
