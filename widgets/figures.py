"""Plotly figures of every plot the notebooks and docs use (data in, ``go.Figure`` out).

The figures of episodes live here (tactile signals, failure gallery,
normalisation); the knobs and fingertips are in `sim_figures`, the
models and results (ELBO terms, predictions, prediction errors, t-SNE paths,
Q-values, success rates) in `model_figures`; both are re-exported, so
``haptic_click.widgets.figures`` holds them all. Every function is pure: it
reads its arguments and returns a new figure whose traces are named as its
docstring says (tests and apps find them by name).

Call `setup_notebook_plotly` once at the top of a notebook, so the
figures render offline and in the built docs.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
import plotly.io as pio
from plotly.io.base_renderers import NotebookRenderer
from plotly.subplots import make_subplots

from haptic_click.sim import FAILURES

from .episodes import episode_from_dataset, summary_signals
from .model_figures import (
    clicked_probe_figure,  # noqa: F401  (re-exported)
    elbo_figure,  # noqa: F401  (re-exported)
    path_hover,  # noqa: F401  (re-exported)
    prediction_error_bars,  # noqa: F401
    prediction_error_table,  # noqa: F401  (re-exported)
    prediction_figure,  # noqa: F401  (re-exported)
    probe_figure,  # noqa: F401  (re-exported)
    q_values_figure,  # noqa: F401  (re-exported)
    success_rate_figure,  # noqa: F401  (re-exported)
    tsne_figure,  # noqa: F401  (re-exported)
    tsne_panels,  # noqa: F401  (re-exported)
)
from .sim_figures import (
    detent_curve,  # noqa: F401  (re-exported)
    detent_torque_figure,  # noqa: F401  (re-exported)
    fingertip_figure,  # noqa: F401
    fingertip_geometry,  # noqa: F401  (re-exported)
    nominal_knob_params,  # noqa: F401  (re-exported)
    update_fingertip_figure,  # noqa: F401  (re-exported)
)
from .style import (
    FAILURE_COLOR,
    PRESSURE_SCALE,
    REWARD_COLORS,
    SIGNAL_COLORS,
    TEMPLATE,
    add_cursor,
    add_phase_bands,
    axis_refs,
    vline_trace,
)


_MATHJAX_CDN = re.compile(r'<script src="https?://[^"]*mathjax[^"]*"></script>', re.IGNORECASE)


class OfflineNotebookRenderer(NotebookRenderer):
    """plotly's ``"notebook"`` renderer, minus the MathJax ``<script src=...cdn...>`` of every figure.

    The stock renderer embeds plotly.js once (offline) but still adds a
    MathJax script from a CDN to each figure; in a page viewed offline or
    behind a firewall that synchronous script can stall rendering. Our
    figures use no LaTeX, so the tag is dropped.
    """

    def to_mimebundle(self, fig_dict):
        bundle = super().to_mimebundle(fig_dict)
        bundle["text/html"] = _MATHJAX_CDN.sub("", bundle["text/html"])
        return bundle


def setup_notebook_plotly(renderer: str = "notebook", template: str = TEMPLATE) -> None:
    """Make ``fig.show()`` render offline, in Jupyter and in the built docs.

    With ``"notebook"`` (the default), plotly.js is embedded once in the
    output of the cell that calls this function and every later figure uses
    it: pages render without internet (``"notebook_connected"`` would fetch
    plotly.js from a CDN) and the executed notebook carries everything a
    static page needs. The ``"notebook"`` entry of plotly's registry is
    replaced by `OfflineNotebookRenderer`, which also drops the
    MathJax CDN tag plotly adds to each figure. Keep the output of this cell
    in the built page: without it the figures are blank.

    Args:
        renderer: plotly renderer name.
        template: default plotly template.
    """
    if renderer == "notebook" and not isinstance(pio.renderers["notebook"], OfflineNotebookRenderer):
        pio.renderers["notebook"] = OfflineNotebookRenderer(connected=False)
    pio.templates.default = template
    pio.renderers.default = renderer


def _episode(data, episode: int | None) -> dict[str, Any]:
    """An episode dict from an episode dict, or a dataset and an index."""
    if isinstance(data, Mapping):
        return dict(data)
    return episode_from_dataset(data, 0 if episode is None else episode)


# --------------------------------------------------------------------------- signals
def _reward_traces(t: np.ndarray, rewards: np.ndarray, y: float, showlegend: bool = True, **kwargs) -> list[go.Scatter]:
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
    for tr in _reward_traces(t, np.asarray(ep["rewards"]), hi + 0.12 * span):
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


def failure_examples(datasets) -> dict[str, tuple[str, int]]:
    """The first episode of every outcome found: ``{"success" | reason: (knob, index)}``.

    Args:
        datasets: a ``HapticDataset`` or a mapping knob name -> dataset, each
            with ``truth["failure"]`` (``""`` for a success).

    Returns:
        Ordered as ``"success"`` then ``sim.FAILURES``; reasons never seen are absent.
    """
    if not isinstance(datasets, Mapping):
        datasets = {datasets.meta.get("knob", "data"): datasets}
    found: dict[str, tuple[str, int]] = {}
    for knob, ds in datasets.items():
        if "failure" not in ds.truth:
            raise ValueError(f"dataset {knob!r} has no truth['failure']")
        for i, reason in enumerate(ds.truth["failure"]):
            found.setdefault(str(reason) or "success", (knob, i))
    return {k: found[k] for k in ("success", *FAILURES) if k in found}


def failure_gallery_figure(datasets, cols: int = 2) -> go.Figure:
    """One panel per outcome (a success, then every failure mode found), one example each.

    Each panel shows the ``"finger 1 pad"`` and ``"column asymmetry"``
    signals, ``"knob angle"`` (degrees, right axis, ground truth), the
    ``"click"`` and ``"stop"`` (vertical lines) and ``"reward -1"`` markers,
    with the phases shaded. Trace names repeat per panel; ``meta`` of every
    trace is the panel's outcome. Subplot titles: ``"<outcome>: <knob> #<i>"``.

    Args:
        datasets: as `failure_examples`.
        cols: panels per row.
    """
    if not isinstance(datasets, Mapping):
        datasets = {datasets.meta.get("knob", "data"): datasets}
    examples = failure_examples(datasets)
    rows = -(-len(examples) // cols)
    titles = [f"{mode}: {knob} #{i}" for mode, (knob, i) in examples.items()]
    fig = make_subplots(
        rows=rows,
        cols=cols,
        subplot_titles=titles,
        vertical_spacing=0.1 / max(rows / 4, 1),
        horizontal_spacing=0.12,
        specs=[[{"secondary_y": True}] * cols] * rows,
    )
    for k, (mode, (knob, i)) in enumerate(examples.items()):
        ep = episode_from_dataset(datasets[knob], i)
        r, c = k // cols + 1, k % cols + 1
        t = np.arange(len(ep["obs"])) * ep["dt"]
        sig = summary_signals(ep["obs"])
        first = k == 0
        for name in ("finger 1 pad", "column asymmetry"):
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=sig[name],
                    mode="lines",
                    name=name,
                    meta=mode,
                    line=dict(color=SIGNAL_COLORS[name]),
                    legendgroup=name,
                    showlegend=first,
                ),
                row=r,
                col=c,
            )
        if ep["knob_angle"] is not None:
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=np.degrees(ep["knob_angle"]),
                    mode="lines",
                    name="knob angle",
                    meta=mode,
                    line=dict(color="#333333", dash="dot"),
                    legendgroup="knob angle",
                    showlegend=first,
                ),
                row=r,
                col=c,
                secondary_y=True,
            )
        y0, y1 = min(v.min() for v in sig.values()), max(v.max() for v in sig.values())
        span = max(y1 - y0, 0.1)
        for key, name, color in (("click_step", "click", FAILURE_COLOR), ("stop_step", "stop", "#1f77b4")):
            if ep[key] >= 0:
                fig.add_trace(
                    vline_trace(
                        ep[key] * ep["dt"], y0, y1, name, color=color, meta=mode, legendgroup=name, showlegend=first
                    ),
                    row=r,
                    col=c,
                )
        # the -1 labels come at the end, where the knob angle is high: a row of small crosses at the bottom
        for tr in _reward_traces(t, ep["rewards"], y0 - 0.12 * span, showlegend=first, meta=mode)[1:]:
            tr.marker.size = 7
            fig.add_trace(tr, row=r, col=c)
        add_phase_bands(fig, ep["phase"], ep["dt"], rows=[r], col=c, legend=first)
        fig.update_yaxes(range=[y0 - 0.2 * span, y1 + 0.08 * span], row=r, col=c, secondary_y=False)
        fig.update_xaxes(range=[0, t[-1] + ep["dt"]], row=r, col=c)
        fig.update_yaxes(
            title_text="deg",
            secondary_y=True,
            row=r,
            col=c,
            showgrid=False,
            tickmode="auto",
            nticks=4,
            rangemode="tozero",
            tickformat=".0f",
        )
    fig.update_layout(
        template=TEMPLATE,
        height=250 * rows + 120,
        title="Every outcome in the data: one example each (ground-truth angle dotted)",
        legend=dict(orientation="h", y=-0.06),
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
