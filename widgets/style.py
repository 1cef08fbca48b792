"""Shared look of every figure: colours, phase bands, cursors, colour scales.

Small helpers used by every figure module and the apps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import plotly.colors as pcolors
import plotly.graph_objects as go

from haptic_click.sim import PHASES

PHASE_COLORS = ("#d9d9d9", "#fdd49e", "#9ecae1")
"""Band colours of the phases 0 hold, 1 rotate, 2 stop."""
SUCCESS_COLOR = "#1f5fbf"
"""Successful paths and episodes (blue, as in the paper's Fig. 5)."""
FAILURE_COLOR = "#d62728"
"""Failed paths and episodes (red)."""
REWARD_COLORS = {1: "#2ca02c", -1: "#000000"}
"""Markers of the frames labelled +1 (green) and -1 (black)."""
ACTION_COLORS = ("#7f7f7f", "#ff7f0e", "#1f77b4")
"""Lines of Q(hold), Q(rotate), Q(stop)."""
PRESSURE_SCALE = "RdBu_r"
"""Normalised readings: -1 blue, 0 white, +1 red."""
SIGNAL_COLORS = {"finger 1 pad": "#1f77b4", "finger 2 pad": "#ff7f0e", "column asymmetry": "#9467bd"}
MODEL_COLORS = {
    "chance": "#9e9e9e",
    "non_recurrent": "#ff7f0e",
    "lstm": "#2ca02c",
    "ours_no_explore": "#8fb8e8",
    "ours": "#1f5fbf",
}
"""Bars and lines of the models and rows of results.json (other names get plotly's defaults)."""
TEMPLATE = "plotly_white"
_SCALE = pcolors.get_colorscale(PRESSURE_SCALE)


def pressure_colors(values) -> list[str]:
    """Map normalised readings (clipped to [-1, 1]) to ``rgb(...)`` strings of `PRESSURE_SCALE`."""
    v = np.clip(np.nan_to_num(np.asarray(values, float).ravel()), -1.0, 1.0)
    return pcolors.sample_colorscale(_SCALE, list((v + 1.0) / 2.0))


def axis_refs(fig: go.Figure, row: int = 1, col: int = 1) -> tuple[str, str]:
    """``(xref, yref)`` of a subplot, e.g. ``("x2", "y2")`` (``("x", "y")`` without subplots)."""
    try:
        sub = fig.get_subplot(row, col)
    except Exception:  # a figure not made with make_subplots
        return "x", "y"
    if sub is None:
        return "x", "y"
    names = sub.xaxis.plotly_name, sub.yaxis.plotly_name
    return tuple(n.replace("axis", "") for n in names)  # type: ignore[return-value]


def phase_segments(phase) -> list[tuple[int, int, int]]:
    """Runs of equal phase: ``[(phase, first_row, last_row), ...]``."""
    phase = np.asarray(phase)
    out, start = [], 0
    for t in range(1, len(phase) + 1):
        if t == len(phase) or phase[t] != phase[start]:
            out.append((int(phase[start]), start, t - 1))
            start = t
    return out


def add_phase_bands(
    fig: go.Figure, phase, dt: float, rows: Sequence[int] = (1,), col: int = 1, legend: bool = True
) -> None:
    """Shade the phases behind subplots: one rectangle per run of equal phase and row.

    Phase ``a_t`` is executed during ``((t-1) dt, t dt]`` and ``o_t`` is
    read at its end (frames are plotted at ``t dt``), so row ``t``'s band
    spans ``[(t-1) dt, t dt]`` (row 0, the reset frame, is a point at 0).
    With ``legend``, one legend entry per phase is added as an empty trace
    named ``"phase: <name>"``.
    """
    for row in rows:
        xref, yref = axis_refs(fig, row, col)
        for ph, a, b in phase_segments(phase):
            fig.add_shape(
                type="rect",
                xref=xref,
                yref=f"{yref} domain",
                x0=max(a - 1, 0) * dt,
                x1=b * dt,
                y0=0,
                y1=1,
                fillcolor=PHASE_COLORS[ph],
                opacity=0.45,
                line_width=0,
                layer="below",
                name=f"phase {PHASES[ph]}",
            )
    if legend:
        for ph in sorted({p for p, _, _ in phase_segments(phase)}):
            fig.add_trace(
                go.Scatter(
                    x=[None],
                    y=[None],
                    mode="markers",
                    name=f"phase: {PHASES[ph]}",
                    marker=dict(symbol="square", size=12, color=PHASE_COLORS[ph]),
                    legendgroup="phase",
                )
            )


def _panels(fig: go.Figure) -> list[tuple[str, str]]:
    """``(xref, yref)`` of every panel of a figure (secondary y axes left out)."""
    out = []
    for key in sorted((k for k in fig.layout if k.startswith("yaxis")), key=lambda k: int(k[5:] or 1)):
        axis = fig.layout[key]
        if not axis.overlaying:
            out.append((axis.anchor if axis.anchor and axis.anchor != "free" else "x", "y" + key[5:]))
    return out or [("x", "y")]


def add_cursor(fig: go.Figure, x: float | None) -> None:
    """A vertical line named ``"cursor"`` through every panel (hidden when ``x`` is None).

    One line shape per panel, each spanning its panel's height only, so the
    cursor never crosses the subplot titles between the panels.
    """
    for xref, yref in _panels(fig):
        fig.add_shape(
            type="line",
            xref=xref,
            yref=f"{yref} domain",
            x0=x or 0.0,
            x1=x or 0.0,
            y0=0,
            y1=1,
            line=dict(color="black", width=2),
            name="cursor",
            visible=x is not None,
        )


def move_cursor(fig: go.Figure, x: float | None) -> None:
    """Move (or hide, for None) the ``"cursor"`` lines of a figure in place."""
    found = False
    for shape in fig.layout.shapes:
        if shape.name == "cursor":
            shape.update(x0=x or 0.0, x1=x or 0.0, visible=x is not None)
            found = True
    if not found:
        add_cursor(fig, x)


def vline_trace(
    x: float,
    y0: float,
    y1: float,
    name: str,
    color: str = "black",
    dash: str = "dash",
    showlegend: bool = True,
    **kwargs,
) -> go.Scatter:
    """A vertical line as a trace (so it has a legend entry and tests can find it by name)."""
    return go.Scatter(
        x=[x, x],
        y=[y0, y1],
        mode="lines",
        name=name,
        showlegend=showlegend,
        line=dict(color=color, dash=dash, width=1.5),
        hoverinfo="name",
        **kwargs,
    )


def traces_named(fig: go.Figure, name: str) -> list:
    """Every trace of ``fig`` whose name is ``name`` (tests and apps find traces by name)."""
    return [t for t in fig.data if t.name == name]


def reward_traces(t: np.ndarray, rewards: np.ndarray, y: float, showlegend: bool = True, **kwargs) -> list[go.Scatter]:
    """Markers ``"reward +1"`` and ``"reward -1"`` at height ``y`` over the frames ``t`` [T] with those labels."""
    out = []
    for r, symbol in ((1, "triangle-up"), (-1, "x")):
        sel = rewards == r
        out.append(
            go.Scatter(
                x=t[sel],
                y=np.full(sel.sum(), y),
                mode="markers",
                name=f"reward {r:+d}",
                showlegend=showlegend,
                legendgroup=f"reward {r:+d}",
                marker=dict(symbol=symbol, size=9, color=REWARD_COLORS[r]),
                **kwargs,
            )
        )
    return out
