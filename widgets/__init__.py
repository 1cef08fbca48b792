"""Interactive figures, apps and the 3D viewer for haptic_click.

Installed as ``haptic_click.widgets``. Importing the package imports nothing
heavy: the names below load their submodule on first use.

- ``haptic_click.widgets.figures``: plotly figures of every plot (pure
  functions, data in, ``go.Figure`` out) and ``setup_notebook_plotly``; it re-exports
  the figures of one module per kind (``tactile_figures``, ``failure_figures``,
  ``sim_figures``, ``fingertip_figures``, ``model_figures``, ``latent_figures``,
  ``probe_figures``, ``q_value_figures``, ``result_figures``); ``control_figures``:
  the figures of Algorithm 1 and the closed-loop results; ``style``: their shared look;
- ``haptic_click.widgets.apps``: ipywidgets apps on ``FigureWidget``, one module
  each (``TactileScrubber`` of ``scrubber``, ``LatentExplorer`` of ``explorer``,
  ``PolicyStepper`` of ``stepper``, ``KnobLab`` of ``knob_lab``); ``app_base`` what
  they share (figure widgets as wide as the output, each a ``SharedBundleFigureWidget``
  of ``plotly_bundle``: the page loads plotly's 5 MB front end once, not once per figure);
- ``haptic_click.widgets.episodes``: episode dicts from datasets, simulator
  runs and closed-loop policy runs (numpy only; the keys in ``episode_schema``);
- ``haptic_click.widgets.viewer``: the viser 3D scene of the gripper turning a
  knob (``KnobViewer`` of ``knob_viewer``, ``serve``, ``record``; its geometry in ``viewer_scene``).
"""

from __future__ import annotations

import importlib
import pkgutil

_MODULES = frozenset(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))
"""The submodules, imported on first use as attributes (``haptic_click.widgets.figures``)."""
_EXPORTS = {
    # figures (figures.py re-exports the modules of each kind of figure)
    **{
        name: "figures"
        for name in (
            "setup_notebook_plotly",
            "detent_torque_figure",
            "fingertip_figure",
            "fingertip_geometry",
            "update_fingertip_figure",
            "tactile_figure",
            "failure_examples",
            "failure_gallery_figure",
            "normalisation_figure",
            "elbo_figure",
            "prediction_figure",
            "prediction_error_bars",
            "prediction_error_table",
            "probe_figure",
            "tsne_figure",
            "tsne_panels",
            "q_values_figure",
            "success_rate_figure",
            "clicked_probe_figure",
            "path_hover",
        )
    },
    **{name: "apps" for name in ("TactileScrubber", "PolicyStepper", "KnobLab")},
    "LatentExplorer": "explorer",
    "pca_paths": "explorer",
    **{
        name: "episodes"
        for name in ("episode_from_dataset", "simulate_episode", "policy_episode", "summary_signals", "check_episode")
    },
    **{
        name: "control_figures"
        for name in ("transition_mix_figure", "q_history_figure", "bellman_figure", "q_margin_figure")
    },
    **{name: "result_figures" for name in ("failure_reasons_figure", "stop_timing_figure", "paper_success_figure")},
}


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_EXPORTS)
