"""Plotly figures of the simulator's knobs: the detent torque against travel, nominal and per episode.

Pure functions (data in, ``go.Figure`` out); re-exported by `figures`. The fingertip
layout is drawn by `fingertip_figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from haptic_click.sim import KNOB_NAMES, KnobSpec, get_knob, switch_torque, wells_torque
from haptic_click.sim.knobs import DEG
from haptic_click.sim.physics import GRID_DEG, GRID_HI_DEG, GRID_LO_DEG, detent_table, draw_knob_params

from ._moved import moved_from
from .style import TEMPLATE


def nominal_knob_params(spec: KnobSpec) -> dict[str, float]:
    """The detent parameters of a knob's nominal mechanism (no per-episode variation), rad and N·m."""
    if spec.mechanism == "switch":
        return {
            "click_start": spec.click_start_deg * DEG,
            "click_width": spec.click_width_deg * DEG,
            "peak_fraction": spec.peak_fraction,
            "detent_peak": spec.detent_peak_nm,
            "snap": 0.55 * DEG,
        }
    return {
        "spacing": spec.click_width_deg * DEG,
        "capture": spec.capture_deg * DEG,
        "detent_peak": spec.detent_peak_nm,
        "snap": 1.0 * DEG,
    }


def detent_curve(
    spec: KnobSpec, params: Mapping[str, float] | None = None, lo_deg: float = -5.0, hi_deg: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Detent torque against travel: ``(angle_deg [G], torque_nm [G])``.

    Args:
        spec: the knob.
        params: one episode's parameters (``draw_knob_params``); default nominal.
        lo_deg: start of the travel range (deg).
        hi_deg: end of the range (default: 5 deg past the far wall).

    Points inside straight pieces of the tabulated curve are dropped (the
    line through the others is the same curve), which keeps figures small.
    """
    hi_deg = spec.wall_deg + 5.0 if hi_deg is None else hi_deg
    u_deg = np.arange(GRID_LO_DEG, GRID_HI_DEG + GRID_DEG, GRID_DEG)
    keep = (u_deg >= lo_deg) & (u_deg <= hi_deg)
    if params is None:
        p = nominal_knob_params(spec)
        u = u_deg * DEG
        if spec.mechanism == "switch":
            tau = switch_torque(u, p["click_start"], p["click_width"], p["peak_fraction"], p["detent_peak"], p["snap"])
        else:
            tau = wells_torque(u, p["spacing"], p["capture"], p["detent_peak"], p["snap"], spec.n_wells)
    else:
        tau = detent_table(spec, dict(params))
    u_deg, tau = u_deg[keep], np.asarray(tau)[keep]
    bend = np.abs(np.diff(tau, 2)) > 1e-12 * max(float(np.abs(tau).max()), 1e-12)
    corner = np.r_[True, bend, True]
    return u_deg[corner], tau[corner]


def without_free_travel(params: Mapping[str, float]) -> dict[str, float]:
    """One episode's knob parameters with its free travel removed (the mechanism starts at 0)."""
    p = dict(params)
    free = p.pop("free_travel", 0.0)
    p["free_travel"] = 0.0
    if "click_start" in p:
        p["click_start"] -= free
    return p


def detent_torque_figure(knobs: Sequence[str | KnobSpec] = KNOB_NAMES, n_episodes: int = 5, seed: int = 0) -> go.Figure:
    """Detent torque against knob travel, one row per knob.

    Traces per knob (``name``): ``"<knob> nominal"`` (the nominal mechanism)
    and ``"<knob> episode <k>"`` for ``n_episodes`` per-episode draws
    (``draw_knob_params``; a switch that starts on its "on" side clicks
    earlier and softer). Shapes: the far wall (dashed line) and the nominal
    success window (green band). The travel is counted from where the
    mechanism starts: every episode adds its own unknown free travel
    (`KnobSpec.free_travel_deg`) before it, left out here so the curves align.

    Args:
        knobs: knob names or specs.
        n_episodes: per-episode variations drawn per knob (0 = none).
        seed: seed of those draws.
    """
    specs = [get_knob(k) for k in knobs]
    fig = make_subplots(
        rows=len(specs),
        cols=1,
        vertical_spacing=0.08,
        subplot_titles=[f"{s.name}: {s.mechanism} ({s.shape})" for s in specs],
    )
    rng = np.random.default_rng(seed)
    for row, spec in enumerate(specs, 1):
        for k in range(n_episodes):
            u, tau = detent_curve(spec, without_free_travel(draw_knob_params(spec, rng)))
            fig.add_trace(
                go.Scatter(
                    x=u,
                    y=1e3 * tau,
                    mode="lines",
                    name=f"{spec.name} episode {k}",
                    line=dict(color="#bbbbbb", width=1),
                    legendgroup="episodes",
                    showlegend=row == 1 and k == 0,
                ),
                row=row,
                col=1,
            )
        u, tau = detent_curve(spec)
        fig.add_trace(
            go.Scatter(
                x=u, y=1e3 * tau, mode="lines", name=f"{spec.name} nominal", line=dict(color="#1f77b4", width=2.5)
            ),
            row=row,
            col=1,
        )
        lo, hi = spec.success_window_deg()
        fig.add_vrect(x0=lo, x1=hi, fillcolor="#2ca02c", opacity=0.12, line_width=0, row=row, col=1)
        fig.add_vline(x=spec.wall_deg, line_dash="dash", line_color="black", row=row, col=1)
        fig.update_yaxes(title_text="torque (mN·m)", row=row, col=1)
    fig.update_xaxes(
        title_text="knob travel from where the mechanism starts (deg; each episode adds "
        "an unknown free travel before it)",
        row=len(specs),
        col=1,
    )
    fig.update_layout(
        height=260 * len(specs) + 80,
        template=TEMPLATE,
        showlegend=False,
        title="Detent torque against angle (grey: per-episode variation; green: success window; dashed: far wall)",
    )
    return fig


__getattr__ = moved_from(__name__)  # the fingertip figures moved to fingertip_figures.py (one release)
