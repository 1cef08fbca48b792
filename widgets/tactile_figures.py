"""Plotly figures of one episode's tactile signals: `tactile_figure` and `normalisation_figure`.

Pure functions (data in, ``go.Figure`` out); re-exported by `figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from .episode_schema import episode_from_dataset, summary_signals
from .style import (
    FAILURE_COLOR,
    PRESSURE_SCALE,
    SIGNAL_COLORS,
    TEMPLATE,
    add_cursor,
    add_phase_bands,
    axis_refs,
    reward_traces,
    vline_trace,
)


def _episode(data, episode: int | None) -> dict[str, Any]:
    """An episode dict from an episode dict, or a dataset and an index."""
    if isinstance(data, Mapping):
        return dict(data)
    return episode_from_dataset(data, 0 if episode is None else episode)


def tactile_figure(
    data,
    episode: int | None = None,
    prediction=None,
    show_truth: bool = True,
    show_cells: bool = True,
    cursor: int | None = None,
    title: str | None = None,
) -> go.Figure:
    """The tactile signals of one episode, with its phases, rewards and click.

    Rows: (1) summary signals (`summary_signals`); (2) if
    ``show_cells``, a heatmap of all 44 cells over time; (3) if
    ``show_truth`` and the episode has ground truth, the knob and wrist
    angles (never seen by any model). Phase bands shade every row.

    Traces (``name``): ``"finger 1 pad"``, ``"finger 2 pad"``,
    ``"column asymmetry"``; with ``prediction``, the same three prefixed by
    ``"predicted "`` (dashed); ``"reward +1"`` and ``"reward -1"`` markers
    above the signals; ``"click"`` (a vertical line at the simulator's click,
    if it clicked); ``"phase: hold"`` ... (legend entries); ``"cells"``
    (heatmap, ``z`` = ``obs.T`` ``[44, T]``); ``"knob angle"`` and
    ``"gripper angle"`` (degrees). A shape named ``"cursor"`` marks step
    ``cursor`` (hidden when None).

    Args:
        data: an episode dict (`episodes`) or a ``HapticDataset``.
        episode: index into the dataset (ignored for an episode dict).
        prediction: optional ``[T, 44]`` predicted frames, row ``t``
            predicting ``o_t`` (NaN where there is none).
        show_truth: add the ground-truth row.
        show_cells: add the heatmap row.
        cursor: step index of the time cursor.
        title: figure title (default: knob, episode and outcome).
    """
    ep = _episode(data, episode)
    obs = np.asarray(ep["obs"], float)
    T, dt = obs.shape[0], float(ep.get("dt", 0.05))
    t = np.arange(T) * dt
    truth = show_truth and ep.get("knob_angle") is not None
    rows = (
        ["tactile summary"]
        + (["all 44 cells"] if show_cells else [])
        + (["ground truth (never seen by models)"] if truth else [])
    )
    heights = {"tactile summary": 0.45, "all 44 cells": 0.35, "ground truth (never seen by models)": 0.2}
    fig = make_subplots(
        rows=len(rows),
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.06,
        subplot_titles=rows,
        row_heights=[heights[r] for r in rows],
    )
    sig = summary_signals(obs)
    lo = min(float(np.min(v)) for v in sig.values())
    hi = max(float(np.max(v)) for v in sig.values())
    for name, y in sig.items():
        fig.add_trace(
            go.Scatter(x=t, y=y, mode="lines", name=name, line=dict(color=SIGNAL_COLORS[name], width=2)), row=1, col=1
        )
    if prediction is not None:
        pred = np.asarray(prediction, float)
        if pred.shape != obs.shape:
            raise ValueError(f"prediction must have the shape of obs {obs.shape}, got {pred.shape}")
        for name, y in summary_signals(np.nan_to_num(pred)).items():
            y = np.where(np.isnan(pred).any(axis=1), np.nan, y)
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=y,
                    mode="lines",
                    name=f"predicted {name}",
                    line=dict(color=SIGNAL_COLORS[name], width=1.5, dash="dot"),
                ),
                row=1,
                col=1,
            )
            lo, hi = min(lo, np.nanmin(y, initial=lo)), max(hi, np.nanmax(y, initial=hi))
    span = max(hi - lo, 0.1)
    for tr in reward_traces(t, np.asarray(ep["rewards"]), hi + 0.12 * span):
        fig.add_trace(tr, row=1, col=1)
    click = int(ep.get("click_step", -1))
    if click >= 0:
        fig.add_trace(
            vline_trace(click * dt, lo - 0.05 * span, hi + 0.2 * span, "click", color=FAILURE_COLOR), row=1, col=1
        )
    row = 2
    if show_cells:
        fig.add_trace(
            go.Heatmap(
                x=t,
                y=np.arange(44),
                z=obs.T,
                name="cells",
                zmin=-1,
                zmax=1,
                colorscale=PRESSURE_SCALE,
                showscale=False,
                hovertemplate="t=%{x:.2f}s cell %{y}: %{z:.3f}<extra></extra>",
            ),
            row=row,
            col=1,
        )
        fig.update_yaxes(title_text="cell", tickvals=[0, 11, 22, 33, 43], row=row, col=1)
        xref, yref = axis_refs(fig, row, 1)
        fig.add_shape(
            type="line",
            xref=xref,
            yref=yref,
            x0=0,
            x1=t[-1],
            y0=21.5,
            y1=21.5,
            line=dict(color="black", width=1),
            name="finger boundary",
        )
        row += 1
    if truth:
        for key, color in (("knob_angle", "#333333"), ("gripper_angle", "#8c564b")):
            if ep.get(key) is not None:
                fig.add_trace(
                    go.Scatter(
                        x=t,
                        y=np.degrees(ep[key]),
                        mode="lines",
                        name=key.replace("_", " "),
                        line=dict(color=color, dash="solid" if key == "knob_angle" else "dot"),
                    ),
                    row=row,
                    col=1,
                )
        fig.update_yaxes(title_text="deg", row=row, col=1)
    add_phase_bands(fig, ep["phase"], dt, rows=[r for r in range(1, len(rows) + 1) if rows[r - 1] != "all 44 cells"])
    add_cursor(fig, None if cursor is None else cursor * dt)
    fig.update_yaxes(title_text="normalised", row=1, col=1)
    fig.update_xaxes(range=[0, t[-1] + 0.5 * dt] if T > 1 else None)  # the heatmap's last half cell inside
    fig.update_xaxes(title_text="time (s)", row=len(rows), col=1)
    outcome = ep.get("outcome") or ("success" if ep.get("success") else "failure")
    default = f"{ep.get('knob') or 'episode'}{'' if episode is None else f' #{episode}'}: {outcome}"
    fig.update_layout(
        template=TEMPLATE, title=title or default, height=230 + 170 * len(rows), legend=dict(orientation="h", y=-0.12)
    )
    return fig


def normalisation_figure(episode: Mapping[str, Any], cells: Sequence[int] | None = None) -> go.Figure:
    """Raw counts against normalised readings of a few cells of one simulated episode.

    Rows: the raw integer counts (each cell has its own offset and gain) and
    the normalised values (offset at grasp removed, scaled so the stationary
    hold stays within ±0.05, clipped to [-1, 1]). Traces: ``"raw cell <k>"``
    and ``"normalised cell <k>"``; shapes: the ±0.05 band.

    Args:
        episode: an episode dict with ``raw`` (from `simulate_episode`).
        cells: cells to show (default: the 4 that move most).
    """
    if episode.get("raw") is None:
        raise ValueError("the episode has no raw counts; make it with episodes.simulate_episode")
    raw, obs = np.asarray(episode["raw"], float), np.asarray(episode["obs"], float)
    if cells is None:
        cells = [int(k) for k in np.argsort(-obs.std(0))[:4]]
    t = np.arange(len(obs)) * episode.get("dt", 0.05)
    fig = make_subplots(
        rows=2,
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.1,
        subplot_titles=[
            "raw counts (offset and gain differ per cell)",
            "normalised: offset at grasp, hold within ±0.05, clip to [-1, 1]",
        ],
    )
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2"]
    for j, k in enumerate(cells):
        color = palette[j % len(palette)]
        fig.add_trace(
            go.Scatter(x=t, y=raw[:, k], name=f"raw cell {k}", legendgroup=str(k), line=dict(color=color)), row=1, col=1
        )
        fig.add_trace(
            go.Scatter(
                x=t,
                y=obs[:, k],
                name=f"normalised cell {k}",
                legendgroup=str(k),
                line=dict(color=color),
                showlegend=False,
            ),
            row=2,
            col=1,
        )
    fig.add_hrect(y0=-0.05, y1=0.05, fillcolor="#2ca02c", opacity=0.2, line_width=0, row=2, col=1)
    add_phase_bands(fig, episode["phase"], t[1] - t[0] if len(t) > 1 else 0.05, rows=[1, 2])
    fig.update_yaxes(title_text="counts", row=1, col=1)
    fig.update_yaxes(title_text="normalised", row=2, col=1)
    fig.update_xaxes(title_text="time (s)", row=2, col=1)
    fig.update_layout(template=TEMPLATE, height=600, title="What normalisation does")
    return fig
