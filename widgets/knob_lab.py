"""`KnobLab`: change a knob's mechanism and grasp with sliders, and see the episode of a fixed plan change."""

from __future__ import annotations

from typing import Any

import ipywidgets as W
import plotly.graph_objects as go

from haptic_click.sim import KnobSpec, get_knob

from .app_base import App, figure_widget, replace_figure
from .episodes import simulate_episode
from .sim_figures import detent_torque_figure
from .tactile_figures import tactile_figure


class KnobLab(App):
    """Change a knob's mechanism and grasp, and watch the episode of a fixed plan change.

    Every change re-runs one ``BatchSim`` episode of ``spec.replace(...)``
    with the same seed and plan (hold, rotate ``rotation`` degrees, stop) and
    redraws its signals and the detent torque.

    Args:
        knob: knob name or ``KnobSpec`` (the starting point).
        seed: the episode's seed.

    Attributes:
        detent: ``FloatSlider``, peak detent torque (mN·m).
        click_angle: ``FloatSlider``, where the click starts (switch knobs) or
            the wells' capture half-width (the fan), in degrees.
        friction: ``FloatSlider``, shaft Coulomb friction (mN·m).
        grasp: ``FloatSlider``, grasp normal force per finger (N).
        rotation: ``FloatSlider``, the plan's wrist rotation (deg).
        seed: ``IntText``.
        fig: ``FigureWidget`` of `tactile_figure` of the episode.
        fig_detent: ``FigureWidget`` of the modified knob's detent torque.
        info: ``HTML`` outcome; spec: the current ``KnobSpec``; episode: the last episode dict.
        widget: the whole app.
    """

    def __init__(self, knob: str | KnobSpec = "stirrer", seed: int = 0):
        self.base = base = get_knob(knob)
        switch = base.mechanism == "switch"
        click0 = base.click_start_deg if switch else base.capture_deg
        g0 = 0.5 * sum(base.grasp_force_n)
        slider = lambda v, lo, hi, step, d: W.FloatSlider(  # noqa: E731
            value=v,
            min=lo,
            max=hi,
            step=step,
            description=d,
            continuous_update=False,
            style={"description_width": "120px"},
            layout=W.Layout(width="420px"),
        )
        self.detent = slider(
            1e3 * base.detent_peak_nm, 0.0, 4e3 * base.detent_peak_nm, base.detent_peak_nm * 20, "detent (mN·m)"
        )
        self.click_angle = slider(
            click0, 1.0, 3.0 * click0 if switch else 30.0, 0.5, "click start (°)" if switch else "well capture (°)"
        )
        self.friction = slider(1e3 * base.friction_nm, 0.0, 5e3 * base.friction_nm, 0.5, "friction (mN·m)")
        self.grasp = slider(g0, 1.0, 2.0 * base.grasp_force_n[1], 0.5, "grasp force (N)")
        lo, hi = base.chance_rotation_deg
        self.rotation = slider(0.5 * (lo + hi), 5.0, hi * 1.2, 1.0, "plan rotation (°)")
        self.seed = W.IntText(value=int(seed), description="seed", layout=W.Layout(width="160px"))
        self.info = W.HTML()
        self.fig = figure_widget()
        self.fig_detent = figure_widget()
        for w in (self.detent, self.click_angle, self.friction, self.grasp, self.rotation, self.seed):
            w.observe(lambda _: self.regenerate(), names="value")
        controls = W.VBox([self.detent, self.click_angle, self.friction, self.grasp, self.rotation, self.seed])
        self.widget = W.VBox([W.HBox([controls, self.info]), self.fig_detent, self.fig])
        self.regenerate()

    @property
    def spec(self) -> KnobSpec:
        """The knob as the sliders set it."""
        change: dict[str, Any] = {
            "detent_peak_nm": self.detent.value / 1e3,
            "friction_nm": self.friction.value / 1e3,
            "grasp_force_n": (self.grasp.value, self.grasp.value),
        }
        key = "click_start_deg" if self.base.mechanism == "switch" else "capture_deg"
        change[key] = self.click_angle.value
        return self.base.replace(**change)

    def regenerate(self) -> None:
        """Re-run the episode with the current settings and redraw."""
        spec = self.spec
        self.episode = ep = simulate_episode(spec, int(self.seed.value), rotation_deg=self.rotation.value)
        replace_figure(self.fig, self.static_figure())
        detent = detent_torque_figure([spec], n_episodes=0)
        detent.update_layout(height=300, title=f"detent torque of the modified {spec.name}")
        replace_figure(self.fig_detent, detent)
        color = "#2ca02c" if ep["success"] else "#d62728"
        self.info.value = (
            f"<b style='color:{color}'>{ep['outcome']}</b><br>click at step {ep['click_step']}"
            f"<br>stopped at step {ep['stop_step']}<br>{len(ep['obs'])} steps"
        )

    def static_figure(self) -> go.Figure:
        """The static equivalent: the current episode's signals."""
        s = self.spec
        return tactile_figure(
            self.episode,
            title=(
                f"{s.name}: detent {1e3 * s.detent_peak_nm:.0f} mN·m, friction {1e3 * s.friction_nm:.1f} mN·m, "
                f"grasp {s.grasp_force_n[0]:.1f} N → {self.episode['outcome']}"
            ),
        )
