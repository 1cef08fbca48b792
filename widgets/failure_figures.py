"""The failure gallery: one example episode of every outcome found in the data.

Pure functions (data in, ``go.Figure`` out); re-exported by `figures`. The closed-loop
shares of the outcomes are `result_figures.failure_reasons_figure`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from haptic_click.sim import FAILURES

from .episode_schema import episode_from_dataset, summary_signals
from .style import FAILURE_COLOR, SIGNAL_COLORS, TEMPLATE, add_phase_bands, reward_traces, vline_trace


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
        for tr in reward_traces(t, ep["rewards"], y0 - 0.12 * span, showlegend=first, meta=mode)[1:]:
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
