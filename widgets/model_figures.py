"""Plotly figures of the representation models: ELBO terms over training, predictions and their errors.

Pure functions (data in, ``go.Figure`` out); re-exported by `figures`. The latent
state's figures are in `latent_figures` and `probe_figures`, the Q-values in
`q_value_figures`, the closed-loop results in `result_figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ._moved import moved_from
from .style import MODEL_COLORS, TEMPLATE, add_phase_bands


ELBO_TERMS = {
    "loss": "loss (negative ELBO objective)",
    "obs_loglik": "observation log-likelihood",
    "reward_loglik": "reward log-likelihood",
    "kl": "KL (initial + transition)",
}
"""Default panels of `elbo_figure`: history key -> title (nats per step)."""


def elbo_figure(history: Mapping[str, Any], terms: Sequence[str] | None = None) -> go.Figure:
    """Terms of the training objective per epoch, from the history ``train_elbo`` returns.

    One panel per term; traces ``"train <term>"`` (solid) and, with
    validation data, ``"val <term>"`` (dashed). The best validation epoch
    is marked with a vertical line shape. Values are per valid step (nats).

    Args:
        history: ``{"epoch": [...], "train": {term: [...]}, "val": {term: [...]}, "best_epoch": ...}``.
        terms: history keys to draw (default: loss, obs_loglik, reward_loglik
            and kl, those present; a baseline's own terms otherwise).
    """
    train, val = history.get("train", {}), history.get("val", {})
    if terms is None:
        terms = [k for k in ELBO_TERMS if k in train] or [k for k in train if k != "grad_norm"]
    terms = list(terms)
    if not terms:
        raise ValueError("the history has no terms to draw (was the model trained?)")
    epochs = list(history.get("epoch") or range(1, len(train[terms[0]]) + 1))
    cols = 2 if len(terms) > 1 else 1
    rows = -(-len(terms) // cols)
    fig = make_subplots(
        rows=rows,
        cols=cols,
        subplot_titles=[ELBO_TERMS.get(k, k) for k in terms],
        vertical_spacing=0.15,
        horizontal_spacing=0.1,
    )
    for j, key in enumerate(terms):
        r, c = j // cols + 1, j % cols + 1
        for split, data, dash in (("train", train, "solid"), ("val", val, "dash")):
            if key in data:
                fig.add_trace(
                    go.Scatter(
                        x=epochs,
                        y=data[key],
                        mode="lines+markers",
                        name=f"{split} {key}",
                        line=dict(dash=dash, color="#1f77b4" if split == "train" else "#ff7f0e"),
                        marker=dict(size=4),
                    ),
                    row=r,
                    col=c,
                )
        if history.get("best_epoch"):
            fig.add_vline(x=history["best_epoch"], line_dash="dot", line_color="#2ca02c", row=r, col=c)
        fig.update_xaxes(title_text="epoch", row=r, col=c)
    fig.update_layout(
        template=TEMPLATE,
        height=280 * rows + 100,
        title="ELBO terms over training (nats per step; green: best validation epoch)",
    )
    return fig


def prediction_figure(
    obs,
    mean,
    std=None,
    horizon: int = 1,
    cells: Sequence[int] | None = None,
    dt: float = 0.05,
    phase=None,
    title: str | None = None,
) -> go.Figure:
    """Predicted against recorded readings of a few cells, with ±2σ bands.

    ``mean[t]`` (and ``std[t]``) predict ``obs[t + horizon]`` (as
    ``Representation.predict`` returns them); they are drawn at the time they
    predict. One row per cell; traces ``"cell <k> truth"``, ``"cell <k>
    predicted"`` and, with ``std``, ``"cell <k> ±2σ"`` (a filled band).

    Args:
        obs: ``[T, D]`` recorded frames of one episode.
        mean: ``[T, D]`` predicted means.
        std: ``[T, D]`` predictive stds, or None.
        horizon: steps ahead ``h >= 0``.
        cells: cells to draw (default: the 4 with the largest variance).
        dt: control period (s).
        phase: ``[T]`` executed phases, to shade (optional).
        title: figure title.
    """
    obs, mean = np.asarray(obs, float), np.asarray(mean, float)
    if mean.shape != obs.shape or (std is not None and np.shape(std) != obs.shape):
        raise ValueError(f"obs, mean and std must share the shape {obs.shape}")
    T, h = obs.shape[0], int(horizon)
    cells = [int(k) for k in (np.argsort(-obs.var(0))[:4] if cells is None else cells)]
    t = np.arange(T) * dt
    tp = (np.arange(T - h) + h) * dt
    fig = make_subplots(
        rows=len(cells), cols=1, shared_xaxes=True, vertical_spacing=0.04, subplot_titles=[f"cell {k}" for k in cells]
    )
    for r, k in enumerate(cells, 1):
        m = mean[: T - h, k]
        if std is not None:
            s = 2 * np.asarray(std, float)[: T - h, k]
            band_x, band_y = np.concatenate([tp, tp[::-1]]), np.concatenate([m + s, (m - s)[::-1]])
            fig.add_trace(
                go.Scatter(
                    x=band_x,
                    y=band_y,
                    fill="toself",
                    mode="lines",
                    line=dict(width=0),
                    name=f"cell {k} ±2σ",
                    fillcolor="rgba(255,127,14,0.25)",
                    legendgroup="band",
                    showlegend=r == 1,
                    hoverinfo="skip",
                ),
                row=r,
                col=1,
            )
        for x, y, what, color, group in (
            (t, obs[:, k], "truth", "black", "truth"),
            (tp, m, "predicted", "#ff7f0e", "pred"),
        ):
            fig.add_trace(
                go.Scatter(
                    x=x,
                    y=y,
                    mode="lines",
                    name=f"cell {k} {what}",
                    line=dict(color=color, width=1.5),
                    legendgroup=group,
                    showlegend=r == 1,
                ),
                row=r,
                col=1,
            )
    if phase is not None:
        add_phase_bands(fig, phase, dt, rows=range(1, len(cells) + 1))
    fig.update_xaxes(title_text="time (s)", row=len(cells), col=1)
    fig.update_layout(
        template=TEMPLATE,
        height=170 * len(cells) + 120,
        title=title or f"{h}-step predictions against the recording (band: ±2σ)",
    )
    return fig


def _error_rows(results: Mapping[str, Mapping[Any, Sequence[float]]]):
    models = list(results)
    horizons = sorted({int(h) for r in results.values() for h in r})
    get = lambda m, h: results[m].get(h, results[m].get(str(h), (np.nan, np.nan)))  # noqa: E731
    return models, horizons, get


def prediction_error_bars(results: Mapping[str, Mapping[Any, Sequence[float]]], title: str | None = None) -> go.Figure:
    """Mean L2 prediction error per horizon, one bar trace per model, error bars = std.

    Args:
        results: ``{model: {h: (mean, std)}}`` (what ``evaluate.prediction_error``
            returns per model; ``h`` may be an int or a string as in results.json).
        title: figure title.

    Traces: one ``go.Bar`` per model, named by the model, ``x`` = ``"t+<h>"``.
    """
    models, horizons, get = _error_rows(results)
    fig = go.Figure()
    for m in models:
        fig.add_trace(
            go.Bar(
                name=m,
                x=[f"t+{h}" for h in horizons],
                y=[get(m, h)[0] for h in horizons],
                error_y=dict(type="data", array=[get(m, h)[1] for h in horizons]),
                marker_color=MODEL_COLORS.get(m),
            )
        )
    fig.update_layout(
        template=TEMPLATE,
        barmode="group",
        yaxis_title="L2 error over the 44 values",
        yaxis_rangemode="tozero",
        xaxis_title="prediction horizon",
        title=title or "Multi-step prediction error (Table I, left)",
    )
    return fig


def prediction_error_table(results: Mapping[str, Mapping[Any, Sequence[float]]], title: str | None = None) -> go.Figure:
    """The same numbers as a table: one ``go.Table`` trace, rows = models, ``"mean ± std"`` cells."""
    models, horizons, get = _error_rows(results)
    cells = [models] + [[f"{get(m, h)[0]:.3f} ± {get(m, h)[1]:.3f}" for m in models] for h in horizons]
    fig = go.Figure(
        go.Table(
            header=dict(values=["model"] + [f"t+{h}" for h in horizons], align="left"),
            cells=dict(values=cells, align="left"),
            name="prediction error",
        )
    )
    fig.update_layout(
        template=TEMPLATE,
        height=120 + 30 * len(models),
        margin=dict(t=50, b=10),
        title=title or "Prediction error (L2, mean ± std)",
    )
    return fig


__getattr__ = moved_from(__name__)  # the figures it re-exported are found in `figures` (one release)
