"""Plotly figures of Q-values along sequences: one episode's (`q_values_figure`) and many aligned (`q_margin_figure`).

Pure functions (data in, ``go.Figure`` out); `q_values_figure` is re-exported by
`figures`, `q_margin_figure` by `control_figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from haptic_click.sim import PHASES

from .style import ACTION_COLORS, FAILURE_COLOR, SUCCESS_COLOR, TEMPLATE, add_cursor, add_phase_bands, vline_trace


def q_values_figure(
    q_values,
    phase=None,
    chosen=None,
    dt: float = 0.05,
    knob_angle=None,
    click_step: int = -1,
    cursor: int | None = None,
    title: str | None = None,
) -> go.Figure:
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
    names = (
        ["Q-values"]
        + (["phase"] if phase is not None or chosen is not None else [])
        + (["knob angle (ground truth)"] if knob_angle is not None else [])
    )
    fig = make_subplots(
        rows=len(names),
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.07,
        subplot_titles=names,
        row_heights=[0.5] + [0.25] * (len(names) - 1),
    )
    if q_values is not None:
        q = np.asarray(q_values, float)
        for a in range(q.shape[1]):
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=q[:, a],
                    mode="lines+markers",
                    name=f"Q({PHASES[a]})",
                    line=dict(color=ACTION_COLORS[a]),
                    marker=dict(size=4),
                ),
                row=1,
                col=1,
            )
        if chosen is not None:
            c = np.asarray(chosen, int)
            ok = np.flatnonzero(c >= 0)
            fig.add_trace(
                go.Scatter(
                    x=t[ok],
                    y=q[ok, c[ok]],
                    mode="markers",
                    name="chosen",
                    marker=dict(symbol="circle-open", size=11, color="black"),
                ),
                row=1,
                col=1,
            )
    else:
        fig.add_annotation(
            text="this policy has no Q-values", showarrow=False, x=0.5, y=0.5, xref="x domain", yref="y domain"
        )
    row = 2
    if phase is not None or chosen is not None:
        if phase is not None:
            fig.add_trace(
                go.Scatter(
                    x=t, y=np.asarray(phase), name="executed phase", mode="lines", line=dict(shape="hv", color="black")
                ),
                row=row,
                col=1,
            )
        if chosen is not None:
            y = np.asarray(chosen, float)
            y[y < 0] = np.nan  # -1: no decision (the last row)
            fig.add_trace(
                go.Scatter(x=t, y=y, name="chosen phase", mode="markers", marker=dict(color="#ff7f0e", size=7)),
                row=row,
                col=1,
            )
        fig.update_yaxes(tickvals=[0, 1, 2], ticktext=list(PHASES), range=[-0.3, 2.3], row=row, col=1)
        row += 1
    if knob_angle is not None:
        deg = np.degrees(np.asarray(knob_angle, float))
        fig.add_trace(
            go.Scatter(x=t, y=deg, mode="lines", name="knob angle", line=dict(color="#333333")), row=row, col=1
        )
        if click_step >= 0:
            fig.add_trace(
                vline_trace(click_step * dt, float(deg.min()), float(deg.max()), "click", color=FAILURE_COLOR),
                row=row,
                col=1,
            )
        fig.update_yaxes(title_text="deg", row=row, col=1)
    if phase is not None:
        add_phase_bands(fig, phase, dt, rows=range(1, len(names) + 1))
    add_cursor(fig, None if cursor is None else cursor * dt)
    fig.update_xaxes(title_text="time (s)", row=len(names), col=1)
    fig.update_layout(template=TEMPLATE, height=250 + 170 * len(names), title=title or "Q-values along the episode")
    return fig


def q_margin_figure(
    panels: Mapping[str, Sequence[np.ndarray]],
    success,
    align,
    dt: float = 0.05,
    marks=None,
    mark_name: str = "recorded stop",
    x_title: str = "time from the click (s)",
    title: str | None = None,
) -> go.Figure:
    """``Q(stop) - Q(rotate)`` along many sequences, aligned at one step of each, one panel per Q-function.

    Above zero, a greedy policy rotating at that step would stop.

    Args:
        panels: panel title -> per-sequence margins, each ``[T_i]``.
        success: ``[N]`` bool, colours the lines (blue success, red failure).
        align: ``[N]`` step drawn at x = 0 in each sequence.
        dt: control period (s).
        marks: ``[N]`` a step to mark on each line (e.g. the recorded stop; -1: none).
        mark_name: legend name of the marks.
        x_title: x-axis title.
        title: figure title.

    Traces: per panel and sequence, ``go.Scatter`` named ``"success"`` or
    ``"failure"`` (``meta`` = the panel title, ``customdata`` = the sequence
    index), and one ``mark_name`` marker trace per panel.
    """
    success, align = np.asarray(success, bool), np.asarray(align, int)
    fig = make_subplots(
        rows=1, cols=len(panels), subplot_titles=list(panels), shared_yaxes=True, horizontal_spacing=0.05
    )
    shown: set[str] = set()
    for c, (panel, margins) in enumerate(panels.items(), 1):
        mx, my = [], []
        for i, m in enumerate(margins):
            m = np.asarray(m, float)
            x = (np.arange(len(m)) - align[i]) * dt
            name = "success" if success[i] else "failure"
            fig.add_trace(
                go.Scatter(
                    x=x,
                    y=m,
                    mode="lines",
                    name=name,
                    meta=panel,
                    customdata=[i] * len(m),
                    line=dict(color=SUCCESS_COLOR if success[i] else FAILURE_COLOR, width=1),
                    opacity=0.6,
                    legendgroup=name,
                    showlegend=name not in shown,
                    hovertemplate=f"sequence {i}: %{{y:.2f}} at %{{x:.2f}} s<extra>{panel}</extra>",
                ),
                row=1,
                col=c,
            )
            shown.add(name)
            if marks is not None and 0 <= int(marks[i]) < len(m):
                mx.append(x[int(marks[i])]), my.append(m[int(marks[i])])
        if marks is not None:
            fig.add_trace(
                go.Scatter(
                    x=mx,
                    y=my,
                    mode="markers",
                    name=mark_name,
                    meta=panel,
                    marker=dict(symbol="x", size=7, color="black"),
                    legendgroup=mark_name,
                    showlegend=c == 1,
                ),
                row=1,
                col=c,
            )
        fig.add_hline(y=0, line=dict(color="black", width=1), row=1, col=c)
        fig.add_vline(x=0, line=dict(color="#999999", dash="dot"), row=1, col=c)
        fig.update_xaxes(title_text=x_title, row=1, col=c)
    fig.update_yaxes(title_text="Q(stop) − Q(rotate)", row=1, col=1)
    fig.update_layout(template=TEMPLATE, height=430, title=title or "Q(stop) − Q(rotate) along held-out sequences")
    return fig
