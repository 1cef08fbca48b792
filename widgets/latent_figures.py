"""The latent state's paths: projected (`pca_paths`; t-SNE is ``latent.project``'s) and drawn (Fig. 5).

Pure functions (data in, data or ``go.Figure`` out); the figures are re-exported by
`figures`. The probes of the state are drawn by `probe_figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from haptic_click.sim import PHASES

from ._moved import moved_from
from .style import FAILURE_COLOR, REWARD_COLORS, SUCCESS_COLOR, TEMPLATE


PROJECTION_AXES = {"t-SNE": ("t-SNE 1", "t-SNE 2"), "PCA": ("PC 1", "PC 2")}


def pca_paths(states: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The first two principal components of every state of every path together, split back into paths.

    Args:
        states: ``N`` arrays ``[T_i, S]`` (e.g. ``haptic_click.latent.latent_paths``).

    Returns:
        ``N`` float arrays ``[T_i, 2]``.
    """
    x = np.concatenate([np.asarray(s, float) for s in states])
    x = x - x.mean(0)
    _, _, vt = np.linalg.svd(x, full_matrices=False)
    basis = vt[:2].T
    if basis.shape[1] < 2:  # a 1-D state: the second axis is flat
        basis = np.pad(basis, ((0, 0), (0, 2 - basis.shape[1])))
    y = x @ basis
    return np.split(y, np.cumsum([len(s) for s in states])[:-1])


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


def latent_map_figure(paths: Sequence[np.ndarray], episodes: Sequence[Mapping[str, Any]], projection: str) -> go.Figure:
    """The map of `LatentExplorer`: `tsne_figure` of the episodes' paths, and two traces the app fills.

    Traces: those of `tsne_figure` (hover text from the episodes' phases, labels and
    outcomes), then ``"preview"`` (the hovered path, dotted) and ``"now"`` (a marker at
    the selected step), both empty.

    Args:
        paths: ``N`` arrays ``[T_i, 2]`` of the projection.
        episodes: the ``N`` episode dicts (`episodes`) the paths come from.
        projection: its name (``"t-SNE"``, ``"PCA"`` or another), for the axes and the title.
    """
    fig = tsne_figure(
        paths,
        [ep["success"] for ep in episodes],
        [ep["rewards"] for ep in episodes],
        phases=[ep["phase"] for ep in episodes],
        outcomes=[ep["outcome"] for ep in episodes],
        axes=PROJECTION_AXES.get(projection, (f"{projection} 1", f"{projection} 2")),
        title=f"{projection} of the inferred states of held-out episodes: hover to preview, click to select",
    )
    line = dict(color="#444444", width=2.5, dash="dot")
    marker = dict(size=16, color="#ffbf00", line=dict(color="black", width=2))
    fig.add_trace(go.Scatter(x=[], y=[], mode="lines", name="preview", hoverinfo="skip", line=line))
    fig.add_trace(go.Scatter(x=[], y=[], mode="markers", name="now", hoverinfo="skip", marker=marker))
    fig.update_layout(height=520, margin=dict(t=60, b=40, l=40, r=20))
    return fig


__getattr__ = moved_from(__name__)  # the probe figures moved to probe_figures.py (one release)
