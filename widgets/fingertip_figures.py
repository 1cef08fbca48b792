"""Plotly figures of the PR2 fingertips: both arrays' 44 cells at their positions, coloured by a frame.

Pure functions (data in, ``go.Figure`` out); re-exported by `figures`.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from haptic_click.sim import LAYOUT

from .style import PRESSURE_SCALE, TEMPLATE, pressure_colors


_REGION_COLORS = {"pad": "#c6dbef", "side": "#fdd0a2", "tip": "#c7e9c0", "back": "#dadaeb"}


def fingertip_geometry() -> dict[str, np.ndarray]:
    """Where the 44 cells are drawn by `fingertip_figure`, in mm.

    Each finger is drawn in its own frame (the second is the first mirrored
    in y and z, so one table describes both): ``u`` across the pad (the
    layout's z), ``v`` along the finger toward the tip (x). Pad and side
    cells sit at their real ``(z, x)``; the tip cells, which face along x,
    are drawn in a band just beyond the distal end with their extent across
    the finger as seen from the tip; the back cell, behind the pad, is drawn
    beside the finger at its real x.

    Returns:
        ``u``, ``v``, ``w``, ``h`` ``[44]`` (centre and size), ``finger``
        ``[44]`` (1 or 2), ``cell`` ``[44]`` (index within the finger),
        ``region`` ``[44]`` (layout region names).
    """
    c, s, n = LAYOUT.center, LAYOUT.size, LAYOUT.normal
    u, v, w, h = (np.zeros(22) for _ in range(4))
    for i, region in enumerate(LAYOUT.region):
        if region == "pad":
            u[i], v[i], w[i], h[i] = c[i, 2], c[i, 0], s[i, 0], s[i, 1]
        elif region.startswith("side"):
            u[i], v[i], w[i], h[i] = c[i, 2], c[i, 0], s[i, 1], s[i, 0]
        elif region.startswith("tip"):  # seen from the tip: extent across z of the (tilted) face
            u[i], v[i], w[i], h[i] = c[i, 2], 34.5, s[i, 0] * np.sqrt(max(1 - n[i, 2] ** 2, 0.0)), s[i, 1]
        else:  # back
            u[i], v[i], w[i], h[i] = 19.5, c[i, 0], s[i, 1], s[i, 0]
    tile = lambda x: np.concatenate([x, x])  # noqa: E731
    return {
        "u": tile(u),
        "v": tile(v),
        "w": tile(w),
        "h": tile(h),
        "finger": np.repeat([1, 2], 22),
        "cell": tile(np.arange(22)),
        "region": np.array(list(LAYOUT.region) * 2),
    }


def _region_color(region: str) -> str:
    return _REGION_COLORS[region.split("(")[0].split("-")[0]]


def _label_colors(fills: list[str], idx) -> list[str]:
    """White cell labels on dark cells, dark ones elsewhere (``fills``: ``rgb(...)`` or ``#rrggbb``)."""
    out = []
    for k in idx:
        f = fills[k]
        rgb = (
            [int(f[i : i + 2], 16) for i in (1, 3, 5)]
            if f.startswith("#")
            else [float(v) for v in f[f.index("(") + 1 : -1].split(",")[:3]]
        )
        luminance = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2]
        out.append("white" if luminance < 140 else "#222222")
    return out


def fingertip_figure(frame=None, title: str | None = None, show_ids: bool = True) -> go.Figure:
    """Both fingertips' 22 cells each, drawn at their positions (see `fingertip_geometry`).

    Traces: ``"finger 1"`` and ``"finger 2"``, one marker per cell at its
    centre, ``marker.color`` = the frame's values (cells 0-21 and 22-43)
    on the shared colour axis (-1 blue, +1 red), hover text = cell, region,
    sensitivity and value. The cells themselves are rectangle shapes named
    ``"cell <k>"`` (k = 0..43) filled with the same colours. Without a frame
    the cells are coloured by region and the markers show the sensitivity.

    Args:
        frame: ``[44]`` normalised values, or None (layout only).
        title: figure title.
        show_ids: print the cell index on each cell.
    """
    g = fingertip_geometry()
    fig = make_subplots(
        rows=1, cols=2, horizontal_spacing=0.06, subplot_titles=["finger 1 (cells 0-21)", "finger 2 (cells 22-43)"]
    )
    cpn = np.tile(LAYOUT.counts_per_n, 2)
    values = None if frame is None else np.asarray(frame, float).reshape(-1)
    if values is not None and values.shape != (44,):
        raise ValueError(f"frame must have 44 values, got {values.shape}")
    fills = pressure_colors(values) if values is not None else [_region_color(r) for r in g["region"]]
    for k in range(44):
        col = int(g["finger"][k])
        x0, y0 = g["u"][k] - g["w"][k] / 2, g["v"][k] - g["h"][k] / 2
        fig.add_shape(
            type="rect",
            x0=x0,
            x1=x0 + g["w"][k],
            y0=y0,
            y1=y0 + g["h"][k],
            fillcolor=fills[k],
            line=dict(color="#555555", width=1),
            layer="below",
            name=f"cell {k}",
            row=1,
            col=col,
        )
    for f in (1, 2):
        sel = g["finger"] == f
        idx = np.flatnonzero(sel)
        hover = [
            f"cell {k} ({g['region'][k]}), {cpn[k]:.0f} counts/N"
            + ("" if values is None else f"<br>value {values[k]:+.3f}")
            for k in idx
        ]
        if values is None:
            marker = dict(size=6, color="#555555", symbol="circle")
        else:
            marker = dict(
                size=7, color=values[sel], coloraxis="coloraxis", symbol="square", line=dict(color="#555555", width=0.5)
            )
        fig.add_trace(
            go.Scatter(
                x=g["u"][sel],
                y=g["v"][sel],
                name=f"finger {f}",
                mode="markers+text" if show_ids else "markers",
                text=[str(k) for k in idx] if show_ids else None,
                textposition="top center",
                marker=marker,
                textfont=dict(size=9, color=_label_colors(fills, idx)),
                hovertext=hover,
                hoverinfo="text",
                showlegend=False,
            ),
            row=1,
            col=f,
        )
        fig.update_xaxes(title_text="across the pad, z (mm)", range=[-16, 24], row=1, col=f)
        fig.update_yaxes(
            title_text="along the finger, x (mm) → tip",
            range=[-4, 39],
            scaleanchor=f"x{'' if f == 1 else f}",
            row=1,
            col=f,
        )
    fig.update_layout(
        coloraxis=dict(colorscale=PRESSURE_SCALE, cmin=-1, cmax=1, colorbar=dict(title="reading")),
        template=TEMPLATE,
        height=520,
        title=title or "PR2 fingertip layout",
        margin=dict(t=80),
    )
    if values is None:
        fig.update_layout(coloraxis_showscale=False)
        for label, (u, v) in {
            "pad (1600 counts/N)": (0, -2.5),
            "side (400)": (-11.5, 26),
            "tip (600)": (0, 38),
            "back (600)": (19.5, 37),
        }.items():
            for col in (1, 2):
                fig.add_annotation(x=u, y=v, text=label, showarrow=False, font=dict(size=10), row=1, col=col)
    return fig


def update_fingertip_figure(fig: go.Figure, frame) -> None:
    """Recolour a `fingertip_figure` (or its ``FigureWidget``) with a new ``[44]`` frame, in place."""
    values = np.asarray(frame, float).reshape(44)
    fills = pressure_colors(values)
    cpn = np.tile(LAYOUT.counts_per_n, 2)
    region = fingertip_geometry()["region"]
    for shape in fig.layout.shapes:
        if shape.name and shape.name.startswith("cell "):
            shape.fillcolor = fills[int(shape.name[5:])]
    for trace in fig.data:
        if trace.name in ("finger 1", "finger 2"):
            off = 0 if trace.name == "finger 1" else 22
            trace.marker.color = values[off : off + 22]
            if trace.text is not None:
                trace.textfont.color = _label_colors(fills, range(off, off + 22))
            trace.hovertext = [
                f"cell {k} ({region[k]}), {cpn[k]:.0f} counts/N<br>value {values[k]:+.3f}" for k in range(off, off + 22)
            ]
