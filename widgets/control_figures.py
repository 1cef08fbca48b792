"""Plotly figures of control: Algorithm 1's transition sets and Q-learning.

Pure functions (data in, ``go.Figure`` out), used by notebooks 04 and 05:

* `transition_mix_figure`: what a set of transitions holds (action mix
  by phase, reward histogram), e.g. ``D_gt`` against ``D_explore``;
* `q_history_figure`: ``train_q`` histories side by side;
* `bellman_figure`: rewards, Bellman targets and Q along one sequence;
* `q_margin_figure` (of `q_value_figures`): ``Q(stop) - Q(rotate)`` along many
  sequences, aligned at an event (e.g. the click);
* the closed-loop results (`failure_reasons_figure`, `stop_timing_figure`,
  `paper_success_figure`) of `result_figures`.

The last four are re-exported here, so the notebooks find every figure of control in
one module. Traces are named as each docstring says, so tests can find them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from haptic_click.sim import PHASES

from ._moved import moved_from
from .q_value_figures import q_margin_figure
from .result_figures import failure_reasons_figure, paper_success_figure, stop_timing_figure
from .style import ACTION_COLORS, FAILURE_COLOR, MODEL_COLORS, REWARD_COLORS, TEMPLATE

__all__ = [
    "bellman_figure",
    "failure_reasons_figure",
    "paper_success_figure",
    "q_history_figure",
    "q_margin_figure",
    "stop_timing_figure",
    "transition_mix_figure",
]


SET_COLORS = ("#1f5fbf", "#ff7f0e", "#2ca02c", "#9467bd")


def _field(tr: Any, name: str) -> np.ndarray:
    value = tr[name] if isinstance(tr, Mapping) else getattr(tr, name)
    return np.asarray(value)


def transition_mix_figure(sets: Mapping[str, Any], title: str | None = None) -> go.Figure:
    """Composition of transition sets: the action taken in each phase, and the rewards.

    Args:
        sets: name -> transitions with ``phase`` (``a_t``), ``a`` (``a_{t+1}``)
            and ``r`` (``r_{t+1}``), each ``[M]`` (a ``qlearn.Transitions`` or
            a dict of arrays or tensors).
        title: figure title.

    Traces: per set, two ``go.Bar`` named by the set (``meta`` ``"actions"``
    and ``"rewards"``), ``y`` = share of the set's transitions; ``x`` =
    ``"<phase> → <action>"`` pairs and the rewards ``"-1"``, ``"0"``, ``"+1"``.
    """
    pairs = [(p, a) for p in range(3) for a in range(3)]
    fig = make_subplots(
        rows=1,
        cols=2,
        column_widths=[0.68, 0.32],
        horizontal_spacing=0.08,
        subplot_titles=[
            "action a<sub>t+1</sub> chosen in phase a<sub>t</sub> (share of the set)",
            "reward r<sub>t+1</sub> (share of the set)",
        ],
    )
    for k, (name, tr) in enumerate(sets.items()):
        phase, a, r = (_field(tr, f).astype(int) for f in ("phase", "a", "r"))
        n = max(len(a), 1)
        color = SET_COLORS[k % len(SET_COLORS)]
        actions = [int(np.sum((phase == p) & (a == b))) for p, b in pairs]
        rewards = [int(np.sum(r == v)) for v in (-1, 0, 1)]
        for col, meta, x, counts, label, legend in (  # legend None: plotly's default (shown)
            (1, "actions", [f"{PHASES[p]} → {PHASES[b]}" for p, b in pairs], actions, "%{x}", None),
            (2, "rewards", ["-1", "0", "+1"], rewards, "r = %{x}", False),
        ):
            fig.add_trace(
                go.Bar(
                    name=name,
                    meta=meta,
                    x=x,
                    y=np.array(counts) / n,
                    customdata=counts,
                    marker_color=color,
                    legendgroup=name,
                    showlegend=legend,
                    hovertemplate=f"{name}: %{{y:.1%}} (%{{customdata}})<extra>{label}</extra>",
                ),
                row=1,
                col=col,
            )
    fig.update_yaxes(tickformat=".0%", rangemode="tozero")
    fig.update_layout(template=TEMPLATE, barmode="group", height=420, title=title or "What the transition sets hold")
    return fig


def q_history_figure(histories: Mapping[str, Mapping[str, Sequence[float]]], title: str | None = None) -> go.Figure:
    """``train_q`` histories: TD loss, mean ``max_a Q`` on ``D_gt``, and transitions per iteration.

    Args:
        histories: name -> the history ``train_q`` returns (``loss``,
            ``mean_q``, ``n_gt``, ``n_explore``, one value per iteration).
        title: figure title.

    Traces: per history, ``go.Scatter`` named by it with ``meta`` ``"loss"``,
    ``"mean_q"`` and ``"size"`` (``n_gt + n_explore``).
    """
    fig = make_subplots(
        rows=1,
        cols=3,
        horizontal_spacing=0.08,
        subplot_titles=[
            "TD loss (minibatch mean, log scale)",
            "mean max<sub>a</sub> Q(s<sub>t</sub>, a) on D<sub>gt</sub>",
            "transitions per iteration (D<sub>gt</sub> ∪ D<sub>explore</sub>)",
        ],
    )
    for k, (name, h) in enumerate(histories.items()):
        it = np.arange(1, len(h["loss"]) + 1)
        color = MODEL_COLORS.get(name, SET_COLORS[k % len(SET_COLORS)])
        size = np.asarray(h["n_gt"]) + np.asarray(h["n_explore"])
        for col, (meta, y) in enumerate((("loss", h["loss"]), ("mean_q", h["mean_q"]), ("size", size)), 1):
            fig.add_trace(
                go.Scatter(
                    x=it,
                    y=np.asarray(y, float),
                    mode="lines",
                    name=name,
                    meta=meta,
                    line=dict(color=color),
                    legendgroup=name,
                    showlegend=col == 1,
                ),
                row=1,
                col=col,
            )
    fig.update_yaxes(type="log", row=1, col=1)
    fig.update_yaxes(rangemode="tozero", row=1, col=3)
    fig.update_xaxes(title_text="iteration")
    fig.update_layout(template=TEMPLATE, height=380, title=title or "Q-learning (Algorithm 1)")
    return fig


def bellman_figure(
    reward, target, q_taken, dt: float = 0.05, click_step: int = -1, stop_step: int = -1, title: str | None = None
) -> go.Figure:
    """Rewards, Bellman targets and ``Q(s_t, a_{t+1})`` along the transitions of one sequence.

    Transition ``t`` is ``<s_t, a_{t+1}, r_{t+1}, s_{t+1}>``, drawn at ``t * dt``.

    Args:
        reward: ``[M]`` ``r_{t+1}``.
        target: ``[M]`` ``r_{t+1} + gamma (1 - done) max_a' Q'(s_{t+1}, a')``.
        q_taken: ``[M]`` ``Q(s_t, a_{t+1})`` of the network being trained.
        dt: control period (s).
        click_step: step of the click (ground truth, for the eye; -1: none).
        stop_step: first stopped step (-1: none).
        title: figure title.

    Traces: ``"reward r<sub>t+1</sub>"`` (bars), ``"Bellman target"``, ``"Q(s<sub>t</sub>, a<sub>t+1</sub>)"``
    (plotly draws ``<sub>`` as a subscript: no LaTeX in the figures),
    and vertical lines ``"click (truth)"`` and ``"stop"``.
    """
    t = np.arange(len(reward)) * dt
    fig = go.Figure()
    fig.add_trace(
        go.Bar(
            x=t,
            y=np.asarray(reward, float),
            name="reward r<sub>t+1</sub>",
            opacity=0.45,
            marker_color=[REWARD_COLORS.get(int(v), "#bbbbbb") for v in np.asarray(reward)],
        )
    )
    fig.add_trace(
        go.Scatter(
            x=t,
            y=np.asarray(target, float),
            name="Bellman target",
            mode="lines+markers",
            line=dict(color="#333333"),
            marker=dict(size=5),
        )
    )
    fig.add_trace(
        go.Scatter(
            x=t,
            y=np.asarray(q_taken, float),
            name="Q(s<sub>t</sub>, a<sub>t+1</sub>)",
            mode="lines",
            line=dict(color=ACTION_COLORS[2], dash="dash"),
        )
    )
    for step, name, color in ((click_step, "click (truth)", FAILURE_COLOR), (stop_step, "stop", "#1f77b4")):
        if step is not None and step >= 0:
            fig.add_vline(x=step * dt, line=dict(color=color, dash="dot"))
            fig.add_trace(
                go.Scatter(
                    x=[step * dt, step * dt],
                    y=[None, None],
                    name=name,
                    mode="lines",
                    line=dict(color=color, dash="dot"),
                )
            )
    fig.update_layout(
        template=TEMPLATE,
        height=380,
        xaxis_title="time of s<sub>t</sub> (s)",
        yaxis_title="value",
        title=title or "Bellman targets along one sequence",
    )
    return fig


__getattr__ = moved_from(__name__)  # `OUTCOME_COLORS` is result_figures' (one release)
