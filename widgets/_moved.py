"""Old homes of names of the widgets, kept for one release with a `DeprecationWarning`.

A module that names lost puts ``__getattr__ = moved_from(__name__)`` at its end: a
name of `NAMES` read there (``from haptic_click.widgets.viewer import episodes_for_cli``)
warns once, naming the new home, and is the object of the new home. The widgets keep
their own table, so that nothing in them reaches into a private module of the core.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any

_W = "haptic_click.widgets"
NAMES = {
    (f"{_W}.viewer", "episodes_for_cli"): "haptic_click.cli.view",
    (f"{_W}.viewer_scene", "episodes_for_cli"): "haptic_click.cli.view",
    **{
        (f"{_W}.viewer_scene", n): f"{_W}.episodes"
        for n in ("check_episode", "episode_from_dataset", "rest_episode", "as_episodes")
    },
    # 0.1.0: one module per kind of figure, each figure re-exported by `figures` only
    **{
        (f"{_W}.model_figures", n): f"{_W}.figures"
        for n in (
            "clicked_probe_figure",
            "path_hover",
            "probe_figure",
            "q_values_figure",
            "success_rate_figure",
            "tsne_figure",
            "tsne_panels",
        )
    },
    (f"{_W}.model_figures", "rate_interval"): f"{_W}.result_figures",
    (f"{_W}.latent_figures", "probe_figure"): f"{_W}.figures",
    (f"{_W}.latent_figures", "clicked_probe_figure"): f"{_W}.figures",
    **{
        (f"{_W}.sim_figures", n): f"{_W}.figures"
        for n in ("fingertip_figure", "fingertip_geometry", "update_fingertip_figure")
    },
    (f"{_W}.control_figures", "OUTCOME_COLORS"): f"{_W}.result_figures",
    (f"{_W}.explorer", "PROJECTION_AXES"): f"{_W}.latent_figures",
}
"""(old module, name) -> the module that holds the name now."""


def moved_from(module: str) -> Callable[[str], Any]:
    """The module-level ``__getattr__`` of `module`: the names that left it, each with a warning.

    Raises:
        AttributeError: for a name that never was in `module`.
    """

    def __getattr__(name: str) -> Any:
        where = NAMES.get((module, name))
        if where is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        warnings.warn(
            f"{module}.{name} is deprecated and will be removed in the next release; use {where}.{name}",
            DeprecationWarning,
            stacklevel=2,  # the line that read the name (this function is called by the attribute lookup)
        )
        return getattr(importlib.import_module(where), name)

    return __getattr__
