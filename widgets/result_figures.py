"""Plotly figures of closed-loop results: success rates (with the paper's), failure reasons, stop timing.

Pure functions (data in, ``go.Figure`` out), used by notebook 05 and the docs; re-exported by `figures`
and `control_figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from haptic_click.sim import FAILURES
from haptic_click.sim.stats import wilson_interval

from .style import FAILURE_COLOR, MODEL_COLORS, SUCCESS_COLOR, TEMPLATE, axis_refs

OUTCOME_COLORS = dict(
    zip(
        ("success", *FAILURES),
        (SUCCESS_COLOR, "#8c564b", "#d62728", "#ff9896", "#e377c2", "#bcbd22", "#9467bd", "#ff7f0e", "#7f7f7f"),
    )
)
"""Bar colours of ``"success"`` and of every failure reason of the simulator."""


def rate_interval(value) -> tuple[float, float, float, int]:
    """(rate, low, high, episodes) of a success cell (a `success_summary` dict) or of ``(successes, n)``."""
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
        vals = [(rate_interval(results[k][m]) if m in results[k] else (np.nan, np.nan, np.nan, 0)) for k in knobs]
        rate = np.array([v[0] for v in vals])
        fig.add_trace(
            go.Bar(
                name=m,
                x=knobs,
                y=rate,
                marker_color=MODEL_COLORS.get(m),
                customdata=[[v[1], v[2], v[3]] for v in vals],
                error_y=dict(
                    type="data",
                    symmetric=False,
                    array=[v[2] - v[0] for v in vals],
                    arrayminus=[v[0] - v[1] for v in vals],
                ),
                hovertemplate=f"{m}: %{{y:.1%}} [%{{customdata[0]:.1%}}, %{{customdata[1]:.1%}}]"
                " of %{customdata[2]} episodes<extra></extra>",
            )
        )
    fig.update_layout(
        template=TEMPLATE,
        barmode="group",
        yaxis=dict(title="success rate", tickformat=".0%", range=[0, 1.05]),
        title=title or "Closed-loop success (95 % Wilson intervals)",
    )
    return fig


def failure_reasons_figure(results: Mapping[str, Mapping[str, Any]], title: str | None = None) -> go.Figure:
    """Closed-loop outcomes of each policy: the share of successes and of each failure reason.

    Args:
        results: policy -> a ``closed_loop`` result (or a results.json
            ``success`` entry): ``failures`` (reason -> count), ``episodes``,
            and ``successes`` or ``rate``.
        title: figure title.

    Traces: one horizontal ``go.Bar`` per outcome (``"success"``, then the
    reasons in ``sim.FAILURES`` order), named by it, ``y`` = the policies.
    """
    policies = list(results)
    n = {p: int(results[p]["episodes"]) for p in policies}
    wins = {p: int(results[p].get("successes", round(results[p]["rate"] * n[p]))) for p in policies}
    seen = {r for p in policies for r in results[p]["failures"]}
    fig = go.Figure()
    for outcome in ("success", *FAILURES, *sorted(seen - set(FAILURES))):
        if outcome != "success" and outcome not in seen:
            continue
        k = [wins[p] if outcome == "success" else int(results[p]["failures"].get(outcome, 0)) for p in policies]
        fig.add_trace(
            go.Bar(
                name=outcome.replace("_", " "),
                y=policies,
                x=[c / n[p] for c, p in zip(k, policies)],
                orientation="h",
                customdata=k,
                marker_color=OUTCOME_COLORS.get(outcome, "#cccccc"),
                hovertemplate="%{y}: %{x:.0%} (%{customdata} episodes)<extra>" + outcome + "</extra>",
            )
        )
    fig.update_layout(
        template=TEMPLATE,
        barmode="stack",
        height=140 + 45 * len(policies),
        xaxis=dict(tickformat=".0%", range=[0, 1], title="share of the episodes"),
        yaxis=dict(autorange="reversed"),
        legend=dict(orientation="h", y=-0.25, traceorder="normal"),
        title=title or "Closed-loop outcomes per policy",
    )
    return fig


def stop_timing_figure(
    runs: Mapping[str, Mapping[str, Any]], dt: float = 0.05, bin_s: float = 0.05, title: str | None = None
) -> go.Figure:
    """Stop time minus click time (ground truth) of every episode, one row per policy.

    A policy that stops before the click never feels it (the knob stays
    short of it), so those episodes have no delay: each row's title counts
    them, and the episodes that never stopped.

    Args:
        runs: policy -> ``stop_step`` ``[n]`` and ``click_step`` ``[n]`` (-1:
            never happened) and ``success`` ``[n]``.
        dt: control period (s).
        bin_s: histogram bin width (s).
        title: figure title.

    Traces: per policy, ``go.Histogram`` named ``"success"`` and
    ``"failure"`` (``meta`` = the policy), ``x`` = stop minus click (s). A
    policy with nothing to time gets an annotation named ``"empty"`` saying why.
    """
    names = list(runs)
    parts, titles = {}, []
    for p in names:
        stop, click = (np.asarray(runs[p][k], int) for k in ("stop_step", "click_step"))
        ok = np.asarray(runs[p]["success"], bool)
        timed = (stop >= 0) & (click >= 0)
        parts[p] = ((stop - click) * dt, ok, timed)
        titles.append(
            f"{p}: {int(timed.sum())} timed, {int(((stop >= 0) & (click < 0)).sum())} stopped before "
            f"any click, {int((stop < 0).sum())} never stopped (of {len(stop)})"
        )
    fig = make_subplots(
        rows=len(names), cols=1, shared_xaxes=True, subplot_titles=titles, vertical_spacing=0.3 / max(len(names), 1)
    )
    for r, p in enumerate(names, 1):
        d, ok, timed = parts[p]
        for name, sel, color in (("success", ok, SUCCESS_COLOR), ("failure", ~ok, FAILURE_COLOR)):
            fig.add_trace(
                go.Histogram(
                    x=d[sel & timed],
                    name=name,
                    meta=p,
                    marker_color=color,
                    xbins=dict(size=bin_s),
                    legendgroup=name,
                    showlegend=r == 1,
                    opacity=0.75,
                ),
                row=r,
                col=1,
            )
        fig.add_vline(x=0, line=dict(color="black", dash="dot"), row=r, col=1)
        if not timed.any():  # say why the panel is empty rather than leave it blank
            stop = np.asarray(runs[p]["stop_step"], int)
            why = (
                "it stopped before any click in every episode"
                if (stop >= 0).all()
                else "it never stopped"
                if (stop < 0).all()
                else "no episode both clicked and stopped"
            )
            xref, yref = axis_refs(fig, r, 1)
            fig.add_annotation(
                text=f"no stop-minus-click time to draw: {why}",
                showarrow=False,
                x=0.5,
                y=0.5,
                xref=f"{xref} domain",
                yref=f"{yref} domain",
                name="empty",
                font=dict(size=12, color="#555555"),
                bgcolor="white",
            )
    fig.update_xaxes(title_text="stop time − click time (s, ground truth)", row=len(names), col=1)
    fig.update_layout(
        template=TEMPLATE,
        barmode="stack",
        height=110 + 150 * len(names),
        title=title or "When each policy stops, relative to the click",
    )
    return fig


def paper_success_figure(
    success: Mapping[str, Mapping[str, Any]],
    paper: Mapping[str, Sequence[float | None]],
    knob_order: Sequence[str],
    title: str | None = None,
) -> go.Figure:
    """Reproduced success rates (bars, 95 % Wilson intervals) beside the paper's (diamonds).

    Args:
        success: ``{knob: {row: {"rate", "ci95", "episodes"}}}`` (results.json).
        paper: row -> the paper's success in % per knob of ``knob_order`` (None: not reported).
        knob_order: the knobs of the ``paper`` tuples.
        title: figure title.

    Traces: ``go.Bar`` per row named by it; ``go.Scatter`` ``"paper: <row>"``
    for every row the paper reports.
    """
    knobs = list(success)
    rows = list(dict.fromkeys(r for k in knobs for r in success[k]))
    fig = go.Figure()
    for row in rows:
        vals = [rate_interval(success[k][row]) if row in success[k] else (np.nan,) * 3 + (0,) for k in knobs]
        fig.add_trace(
            go.Bar(
                name=row,
                x=knobs,
                y=[v[0] for v in vals],
                marker_color=MODEL_COLORS.get(row),
                offsetgroup=row,
                error_y=dict(
                    type="data",
                    symmetric=False,
                    array=[v[2] - v[0] for v in vals],
                    arrayminus=[v[0] - v[1] for v in vals],
                ),
            )
        )
        ref = [
            paper.get(row, ())[list(knob_order).index(k)] if row in paper and k in knob_order else None for k in knobs
        ]
        if any(v is not None for v in ref):
            fig.add_trace(
                go.Scatter(
                    name=f"paper: {row}",
                    x=knobs,
                    offsetgroup=row,
                    mode="markers",
                    y=[np.nan if v is None else v / 100 for v in ref],
                    marker=dict(
                        symbol="diamond",
                        size=12,
                        color=MODEL_COLORS.get(row, "black"),
                        line=dict(color="black", width=1.5),
                    ),
                )
            )
    fig.update_layout(
        template=TEMPLATE,
        barmode="group",
        scattermode="group",
        yaxis=dict(title="success rate", tickformat=".0%", range=[0, 1.05]),
        title=title or "Closed-loop success: this run (bars, 95 % CI) and the paper (diamonds)",
    )
    return fig
