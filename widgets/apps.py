"""Interactive apps on ``plotly.graph_objects.FigureWidget`` and ipywidgets.

* `TactileScrubber`: both fingertip arrays in their layout, coloured by
  pressure, with a time slider over an episode's signals;
* `LatentExplorer` (in `explorer`): the projected latent paths, hover to
  preview, click to select, a time slider along the selected episode;
* `PolicyStepper`: one closed-loop episode of a policy, step by step:
  Q-values, chosen phase, knob angle and click;
* `KnobLab`: change a knob's mechanism and grasp with sliders and see
  the episode of a fixed plan change.

Every app exposes its controls and figures as attributes and the whole layout
as ``.widget`` (display it, or just leave the app as a cell's last value).
The callbacks run in Python, so tests drive them by setting ``.value``
without a browser. Widgets do not render in a static page: the notebooks
show a static figure after each app (the ``static_figure()`` method).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import ipywidgets as W
import numpy as np
import plotly.graph_objects as go

from haptic_click.sim import KnobSpec, get_knob

from .app_base import App, figure_widget, replace_figure
from .explorer import LatentExplorer  # noqa: F401 (an app among the apps)
from .episodes import PHASES, episode_from_dataset, policy_episode, simulate_episode
from .figures import fingertip_figure, tactile_figure, update_fingertip_figure
from .model_figures import q_values_figure
from .sim_figures import detent_torque_figure
from .style import move_cursor


class TactileScrubber(App):
    """Scrub through an episode: the 44 cells in their layout, and the signals with a time cursor.

    Args:
        dataset: a ``HapticDataset`` or a list of episode dicts (`episodes`).
        episode: the episode shown first.

    Attributes:
        episode: ``IntSlider`` choosing the episode.
        slider: ``IntSlider`` choosing the step ``t``.
        play: ``Play`` driving ``slider``.
        fig_fingertips: ``FigureWidget`` of `fingertip_figure` at step ``t``.
        fig_signals: ``FigureWidget`` of `tactile_figure` with the ``"cursor"`` at ``t``.
        info: ``HTML`` line: time, phase, reward, click.
        widget: the whole app (``VBox``).
    """

    def __init__(self, dataset, episode: int = 0):
        self.dataset = dataset
        n = len(dataset)
        self.episode = W.IntSlider(value=int(episode), min=0, max=n - 1, description="episode", continuous_update=False)
        self.slider = W.IntSlider(value=0, min=0, max=1, description="step t")
        self.play = W.Play(value=0, min=0, max=1, interval=100, description="play")
        W.jslink((self.play, "value"), (self.slider, "value"))
        self.info = W.HTML()
        self.fig_fingertips = figure_widget(
            fingertip_figure(np.zeros(44), show_ids=False), height=430, margin=dict(t=60, b=40)
        )
        self.fig_signals = figure_widget()
        self.episode.observe(lambda ch: self.show_episode(ch["new"]), names="value")
        self.slider.observe(lambda ch: self.show_step(ch["new"]), names="value")
        self.widget = W.VBox(
            [W.HBox([self.episode, self.play, self.slider]), self.info, self.fig_fingertips, self.fig_signals]
        )
        self.show_episode(int(episode))

    def _get(self, i: int) -> dict[str, Any]:
        if isinstance(self.dataset, Sequence) and not hasattr(self.dataset, "obs"):
            return dict(self.dataset[i])
        return episode_from_dataset(self.dataset, i)

    def show_episode(self, i: int) -> None:
        """Load episode ``i``: redraw the signals and go back to step 0."""
        self.current = self._get(int(i))
        T = len(self.current["obs"])
        replace_figure(
            self.fig_signals, tactile_figure(self.current, cursor=0, title=f"episode {i}: {self.current['outcome']}")
        )
        self.slider.max = self.play.max = T - 1
        if self.slider.value != 0:
            self.slider.value = 0  # triggers show_step
        else:
            self.show_step(0)

    def show_step(self, t: int) -> None:
        """Colour the fingertips with frame ``t`` and move the cursor there."""
        ep = self.current
        t = int(np.clip(t, 0, len(ep["obs"]) - 1))
        with self.fig_fingertips.batch_update():
            update_fingertip_figure(self.fig_fingertips, ep["obs"][t])
            self.fig_fingertips.layout.title.text = f"fingertips at t = {t * ep['dt']:.2f} s (step {t})"
        with self.fig_signals.batch_update():
            move_cursor(self.fig_signals, t * ep["dt"])
        click = " · <b>click</b>" if t == ep.get("click_step", -1) else ""
        self.info.value = (
            f"t = {t * ep['dt']:.2f} s · phase <b>{PHASES[int(ep['phase'][t])]}</b> · "
            f"reward {int(ep['rewards'][t]):+d}{click}"
        )

    def static_figure(self) -> go.Figure:
        """The static equivalent for a page: the signals and the fingertips at the click (or the middle)."""
        ep = self.current
        t = ep["click_step"] if ep.get("click_step", -1) >= 0 else len(ep["obs"]) // 2
        return fingertip_figure(ep["obs"][t], title=f"fingertips at step {t} ({ep['outcome']} episode)")


class PolicyStepper(App):
    """Step through one closed-loop ``KnobEnv`` episode of a policy.

    The episode is run up front (``policy.reset()``, then ``policy.act(o_t)``
    until the end); the controls only scrub through it. Q-values are read
    from ``policy.last_q`` (``[n, 3]`` or None) after each ``act``, if the
    policy has it.

    Args:
        knob: knob name or ``KnobSpec``.
        policy: anything with ``reset()`` and ``act(obs [44]) -> int``.
        seed: the episode's seed.
        max_steps: truncation.

    Attributes:
        slider: ``IntSlider`` over the steps; ``prev`` / ``next``: ``Button``;
        play: ``Play`` driving ``slider``; seed: ``IntText``; run: ``Button``
            re-running the episode with ``seed``.
        fig: ``FigureWidget`` of `q_values_figure` with the knob angle.
        info: ``HTML``: step, executed and chosen phase, Q-values, knob angle, click.
        episode: the recorded episode dict.
        widget: the whole app.
    """

    def __init__(self, knob: str | KnobSpec, policy, seed: int = 0, max_steps: int = 160):
        self.knob, self.policy, self.max_steps = get_knob(knob), policy, max_steps
        self.slider = W.IntSlider(value=0, min=0, max=1, description="step t")
        self.play = W.Play(value=0, min=0, max=1, interval=150)
        W.jslink((self.play, "value"), (self.slider, "value"))
        self.prev, self.next = W.Button(description="◀ step"), W.Button(description="step ▶")
        self.seed = W.IntText(value=int(seed), description="seed", layout=W.Layout(width="160px"))
        self.run = W.Button(description="run episode", button_style="primary")
        self.info = W.HTML()
        self.fig = figure_widget()
        self.prev.on_click(lambda _: self._nudge(-1))
        self.next.on_click(lambda _: self._nudge(+1))
        self.run.on_click(lambda _: self.rerun())
        self.slider.observe(lambda ch: self.show_step(ch["new"]), names="value")
        self.widget = W.VBox(
            [W.HBox([self.seed, self.run]), W.HBox([self.prev, self.next, self.play, self.slider]), self.info, self.fig]
        )
        self.rerun()

    def _nudge(self, d: int) -> None:
        self.slider.value = int(np.clip(self.slider.value + d, 0, self.slider.max))

    def rerun(self) -> None:
        """Run the episode for ``seed.value`` and show step 0."""
        self.episode = ep = policy_episode(self.knob, self.policy, int(self.seed.value), self.max_steps)
        replace_figure(self.fig, self.static_figure(cursor=0))
        self.slider.max = self.play.max = len(ep["obs"]) - 1
        if self.slider.value != 0:
            self.slider.value = 0
        else:
            self.show_step(0)

    def static_figure(self, cursor: int | None = None) -> go.Figure:
        """The static equivalent: Q-values, phases and knob angle of the whole episode."""
        ep = self.episode
        return q_values_figure(
            ep["q_values"],
            ep["phase"],
            ep["chosen"],
            ep["dt"],
            ep["knob_angle"],
            ep["click_step"],
            cursor=cursor,
            title=f"{self.knob.name}, seed {self.seed.value}: {ep['outcome']}",
        )

    def show_step(self, t: int) -> None:
        """Move the cursor to step ``t`` and describe the decision taken there."""
        ep = self.episode
        t = int(np.clip(t, 0, len(ep["obs"]) - 1))
        with self.fig.batch_update():
            move_cursor(self.fig, t * ep["dt"])
        q = ep["q_values"]
        q_text = (
            "no Q-values"
            if q is None or np.isnan(q[t]).all()
            else "Q = " + ", ".join(f"{PHASES[a]} {q[t, a]:+.2f}" for a in range(3))
        )
        last = t == len(ep["obs"]) - 1
        chosen = "— (episode over)" if last else PHASES[int(ep["chosen"][t])]
        clicked = ep["click_step"] >= 0 and t >= ep["click_step"]
        self.info.value = (
            f"step {t} ({t * ep['dt']:.2f} s) · executed <b>{PHASES[int(ep['phase'][t])]}</b>"
            f" · next: <b>{chosen}</b> · {q_text}"
            f" · knob {np.degrees(ep['knob_angle'][t]):.1f}°"
            f" · {'clicked' if clicked else 'no click yet'} · outcome {ep['outcome']}"
        )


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
