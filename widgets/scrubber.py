"""`TactileScrubber`: scrub through an episode, its 44 cells in their layout and its signals with a time cursor."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import ipywidgets as W
import numpy as np
import plotly.graph_objects as go

from haptic_click.sim import PHASES

from .app_base import App, figure_widget, replace_figure
from .episode_schema import episode_from_dataset
from .fingertip_figures import fingertip_figure, update_fingertip_figure
from .style import move_cursor
from .tactile_figures import tactile_figure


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
