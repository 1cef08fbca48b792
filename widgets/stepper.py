"""`PolicyStepper`: one closed-loop episode of a policy, step by step (Q-values, chosen phase, knob angle, click)."""

from __future__ import annotations

import ipywidgets as W
import numpy as np
import plotly.graph_objects as go

from haptic_click.sim import PHASES, KnobSpec, get_knob

from .app_base import App, figure_widget, replace_figure
from .episodes import policy_episode
from .q_value_figures import q_values_figure
from .style import move_cursor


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
