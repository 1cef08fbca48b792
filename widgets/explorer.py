"""`LatentExplorer`: the inferred states of held-out episodes, explored path by path and step by step.

A projection of every state (t-SNE, or PCA computed by `pca_paths` in an instant),
linked to one episode's tactile signals, its frame and the model's
prediction of that frame, and a linear probe's "has the click happened yet?"
read from the state. Hovering a path or a marker previews it, a click selects
it (at the step clicked), and a time slider (with play) moves a marker along
the selected path, the cursor in the signals, the frames and the probe
together.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import ipywidgets as W
import numpy as np
import plotly.graph_objects as go

from haptic_click.sim import PHASES

from ._moved import moved_from
from .app_base import App, figure_widget, replace_figure
from .episode_schema import episode_from_dataset
from .fingertip_figures import fingertip_figure, update_fingertip_figure
from .latent_figures import latent_map_figure, path_hover, pca_paths
from .probe_figures import clicked_probe_figure
from .style import move_cursor, traces_named
from .tactile_figures import tactile_figure

__all__ = ["LatentExplorer", "pca_paths"]


class LatentExplorer(App):
    """The projected latent paths, linked to one episode's signals, frames, prediction and probe.

    Hover a path (or a start, star or cross marker) to preview its episode in
    the figure and the ``hover`` line; click it to select that episode at the
    step clicked. The ``step`` slider (and ``play``) move the ``"now"`` marker
    along the selected path, the ``"cursor"`` of the signals and of the probe,
    and recolour the recorded frame and, with a ``model``, its 1-step
    prediction. Everything the model and the probe read is the state; the
    click drawn in the figures is the simulator's ground truth.

    Args:
        paths: ``N`` arrays ``[T_i, 2]`` aligned with ``dataset`` (``haptic_click.latent.project``),
            the ``"t-SNE"`` projection.
        dataset: the ``HapticDataset`` the paths come from.
        model: optional ``Representation``: its 1-step predictions are drawn.
        states: optional ``N`` arrays ``[T_i, S]`` of the states (``latent.latent_paths``);
            they add the ``"PCA"`` projection and feed ``probe``.
        probe: optional classifier of the states with ``predict_proba`` (e.g.
            ``latent.fit_probe(x, clicked, "classification")`` on training episodes).
        projections: optional further projections, name -> ``N`` arrays ``[T_i, 2]``.

    Attributes:
        projection: ``ToggleButtons`` of the projections.
        episode: ``Dropdown`` of episode indices (labelled with their outcome).
        step: ``IntSlider`` over the selected episode's steps; ``play``: ``Play`` driving it.
        fig_map: ``FigureWidget`` of `tsne_figure` plus ``"preview"`` (the hovered
            path) and ``"now"`` (step ``t`` of the selected path) traces.
        fig_frame: ``FigureWidget`` of `fingertip_figure` of ``o_t``.
        fig_predicted: with a model, the same for its prediction of ``o_t`` (else None).
        fig_probe: with states and a probe, ``FigureWidget`` of `clicked_probe_figure` (else None).
        fig_signals: ``FigureWidget`` of `tactile_figure` of the selected episode with its cursor.
        info: ``HTML``: the selected episode at step ``t``; ``hover``: ``HTML``, what is under the mouse.
        widget: the whole app.
    """

    def __init__(
        self,
        paths: Sequence[np.ndarray],
        dataset,
        model=None,
        states=None,
        probe=None,
        projections: Mapping[str, Sequence[np.ndarray]] | None = None,
    ):
        n = len(dataset)
        if len(paths) != n:
            raise ValueError(f"{len(paths)} paths for a dataset of {n} episodes")
        self.dataset, self.model, self.probe = dataset, model, probe
        self.states = None if states is None else [np.asarray(s) for s in states]
        self.projections = {"t-SNE": [np.asarray(p, float) for p in paths]}
        if self.states is not None:
            self.projections["PCA"] = pca_paths(self.states)
        self.projections.update({k: [np.asarray(p, float) for p in v] for k, v in (projections or {}).items()})
        self.episodes = [episode_from_dataset(dataset, i) for i in range(n)]
        self._predictions: dict[int, np.ndarray | None] = {}
        self.current = 0
        labels = [f"{i}: {ep['outcome']}" for i, ep in enumerate(self.episodes)]
        self.projection = W.ToggleButtons(
            options=list(self.projections), description="projection", style={"button_width": "70px"}
        )
        self.episode = W.Dropdown(options=list(zip(labels, range(n))), value=0, description="episode")
        self.step = W.IntSlider(value=0, min=0, max=1, description="step t")
        self.play = W.Play(value=0, min=0, max=1, interval=150, description="play")
        W.jslink((self.play, "value"), (self.step, "value"))
        self.info, self.hover = W.HTML(), W.HTML("<i>hover a path or a marker; click it to select</i>")
        self.fig_map = figure_widget()
        self.fig_frame = self._frame_widget(scale=model is None)
        self.fig_predicted = self._frame_widget(scale=True) if model is not None else None
        self.fig_probe = figure_widget() if self.states is not None and probe is not None else None
        self.fig_signals = figure_widget()
        self.projection.observe(lambda ch: self.draw_map(), names="value")
        self.episode.observe(self._on_episode, names="value")
        self.step.observe(lambda ch: self.show_step(ch["new"]), names="value")
        frames = [f for f in (self.fig_frame, self.fig_predicted) if f is not None]
        frame_row = W.HBox([W.VBox([f], layout=W.Layout(width=f"{100 // len(frames)}%")) for f in frames])
        self.widget = W.VBox(
            [
                W.HBox([self.episode, self.projection]),
                self.hover,
                self.fig_map,
                W.HBox([self.play, self.step]),
                self.info,
                frame_row,
                *([self.fig_probe] if self.fig_probe is not None else []),
                self.fig_signals,
            ]
        )
        self.draw_map()
        self.select(0)

    @staticmethod
    def _frame_widget(scale: bool) -> go.FigureWidget:
        """A compact `fingertip_figure` for half the output's width (no axis titles, no toolbar)."""
        fig = figure_widget(
            fingertip_figure(np.zeros(44), show_ids=False),
            height=360,
            margin=dict(t=70, b=30, l=30, r=10),
            coloraxis_showscale=scale,
        )
        fig.update_xaxes(title_text=None)
        fig.update_yaxes(title_text=None)
        fig._config = {**fig._config, "displayModeBar": False}
        return fig

    # -- the map --------------------------------------------------------------------------------------

    @property
    def paths(self) -> list[np.ndarray]:
        """The paths of the projection shown."""
        return self.projections[self.projection.value]

    def draw_map(self) -> None:
        """Redraw the map in the current projection, keeping the selection and the step."""
        fig = latent_map_figure(self.paths, self.episodes, self.projection.value)
        replace_figure(self.fig_map, fig)
        for trace in self.fig_map.data:
            if trace.customdata is not None or trace.name == "selected":
                trace.on_click(self._on_click)
                trace.on_hover(self._on_hover)
        self._draw_selected()
        self._draw_now()

    def _point(self, trace, points) -> tuple[int, int] | None:
        inds = getattr(points, "point_inds", None)
        if not inds or trace.customdata is None:
            return None
        i, t = np.asarray(trace.customdata)[inds[0]]
        return int(i), int(t)

    def _on_click(self, trace, points, state=None) -> None:
        """``on_click`` of every path and marker: select its episode at the step clicked."""
        picked = self._point(trace, points)
        if picked is not None:
            self.select(*picked)

    def _on_hover(self, trace, points, state=None) -> None:
        """``on_hover`` of every path and marker: preview its episode and describe the point."""
        picked = self._point(trace, points)
        if picked is None:
            return
        i, t = picked
        path = self.paths[i]
        with self.fig_map.batch_update():
            preview = traces_named(self.fig_map, "preview")[0]
            preview.x, preview.y = path[:, 0], path[:, 1]
        ep = self.episodes[i]
        self.hover.value = (
            f"hover: episode {i} ({ep['outcome']}) · step {t} · phase "
            f"{PHASES[int(ep['phase'][t])]} · label {int(ep['rewards'][t]):+d}"
            " — click to select"
        )

    def _draw_selected(self) -> None:
        i, path, ep = self.current, self.paths[self.current], self.episodes[self.current]
        with self.fig_map.batch_update():
            sel = traces_named(self.fig_map, "selected")[0]
            sel.x, sel.y = path[:, 0], path[:, 1]
            sel.customdata = np.column_stack([np.full(len(path), i), np.arange(len(path))])
            sel.hovertext = path_hover(i, len(path), ep["phase"], ep["rewards"], ep["outcome"])

    def _draw_now(self) -> None:
        t = int(np.clip(self.step.value, 0, len(self.paths[self.current]) - 1))
        p = self.paths[self.current][t]
        with self.fig_map.batch_update():
            now = traces_named(self.fig_map, "now")[0]
            now.x, now.y = [p[0]], [p[1]]

    # -- the selected episode ---------------------------------------------------------------------

    def _on_episode(self, change) -> None:
        if change["new"] != self.current:
            self.select(change["new"])

    def predictions(self, i: int) -> np.ndarray | None:
        """``[T, D]`` 1-step predictions of episode ``i`` aligned with its frames (row 0 NaN)."""
        if self.model is None:
            return None
        if i not in self._predictions:
            import torch

            ep = self.episodes[i]
            with torch.no_grad():
                pred = self.model.predict(torch.as_tensor(ep["obs"][None]), torch.as_tensor(ep["phase"][None]), (1,))[
                    1
                ][0].numpy()
            out = np.full_like(ep["obs"], np.nan, dtype=float)
            out[1:] = pred[:-1]
            self._predictions[i] = out
        return self._predictions[i]

    def clicked_probability(self, i: int) -> np.ndarray | None:
        """``[T]`` the probe's P(clicked yet | s_t) along episode ``i`` (None without states and probe)."""
        if self.fig_probe is None:
            return None
        return np.asarray(self.probe.predict_proba(self.states[i])[:, 1], float)

    def select(self, i: int, t: int = 0) -> None:
        """Select episode ``i`` at step ``t``: highlight its path and redraw its signals, frames and probe."""
        self.current = i = int(i)
        self.episode.value = i  # `_on_episode` sees it is already selected
        ep = self.episodes[i]
        self._draw_selected()
        title = f"episode {i}: {ep['outcome']}" + (
            "<br><sup>dotted: the model's 1-step predictions</sup>" if self.model is not None else ""
        )
        replace_figure(self.fig_signals, tactile_figure(ep, prediction=self.predictions(i), cursor=0, title=title))
        if self.fig_probe is not None:
            replace_figure(
                self.fig_probe,
                clicked_probe_figure(self.clicked_probability(i), ep["dt"], ep["phase"], ep["click_step"], cursor=0),
            )
        T = len(ep["obs"])
        t = int(np.clip(t, 0, T - 1))
        with self.step.hold_trait_notifications():
            self.step.max = self.play.max = T - 1
        if self.step.value != t:
            self.step.value = t  # show_step through the slider's callback
        else:
            self.show_step(t)

    def show_step(self, t: int) -> None:
        """Move everything to step ``t`` of the selected episode."""
        ep = self.episodes[self.current]
        t = int(np.clip(t, 0, len(ep["obs"]) - 1))
        self._draw_now()
        with self.fig_signals.batch_update():
            move_cursor(self.fig_signals, t * ep["dt"])
        with self.fig_frame.batch_update():
            update_fingertip_figure(self.fig_frame, ep["obs"][t])
            self.fig_frame.layout.title.text = f"recorded frame o<sub>t</sub> at step {t}"
        pred = self.predictions(self.current)
        if self.fig_predicted is not None:
            with self.fig_predicted.batch_update():
                if t == 0 or np.isnan(pred[t]).any():
                    update_fingertip_figure(self.fig_predicted, np.zeros(44))
                    self.fig_predicted.layout.title.text = "predicted o<sub>t</sub>: none at step 0"
                else:
                    update_fingertip_figure(self.fig_predicted, pred[t])
                    err = float(np.linalg.norm(pred[t] - ep["obs"][t]))
                    self.fig_predicted.layout.title.text = (
                        f"o<sub>t</sub> predicted from step {t - 1} (L2 error {err:.2f})"
                    )
        probe = ""
        if self.fig_probe is not None:
            with self.fig_probe.batch_update():
                move_cursor(self.fig_probe, t * ep["dt"])
            probe = f" · P(clicked yet) <b>{self.clicked_probability(self.current)[t]:.2f}</b>"
        truth = ""
        if ep["click_step"] >= 0:
            truth = f" · ground truth: {'clicked' if t >= ep['click_step'] else 'not clicked yet'}"
        self.info.value = (
            f"episode {self.current} (<b>{ep['outcome']}</b>) · step {t} ({t * ep['dt']:.2f} s)"
            f" · phase <b>{PHASES[int(ep['phase'][t])]}</b> · label "
            f"{int(ep['rewards'][t]):+d}{probe}{truth}"
        )

    def static_figure(self) -> go.Figure:
        """The static equivalent: the map with the selected path and step."""
        return go.Figure(self.fig_map)


__getattr__ = moved_from(__name__)  # `PROJECTION_AXES` moved to latent_figures.py (one release)
