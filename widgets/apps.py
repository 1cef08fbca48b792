"""Interactive apps on ``plotly.graph_objects.FigureWidget`` and ipywidgets.

* `TactileScrubber` (in `scrubber`): both fingertip arrays in their layout, coloured by
  pressure, with a time slider over an episode's signals;
* `LatentExplorer` (in `explorer`): the projected latent paths, hover to
  preview, click to select, a time slider along the selected episode;
* `PolicyStepper` (in `stepper`): one closed-loop episode of a policy, step by step:
  Q-values, chosen phase, knob angle and click;
* `KnobLab` (in `knob_lab`): change a knob's mechanism and grasp with sliders and see
  the episode of a fixed plan change.

Every app exposes its controls and figures as attributes and the whole layout
as ``.widget`` (display it, or just leave the app as a cell's last value).
The callbacks run in Python, so tests drive them by setting ``.value``
without a browser. Widgets do not render in a static page: the notebooks
show a static figure after each app (the ``static_figure()`` method). Each app is in a module of
its own; this one gathers them (``from haptic_click.widgets.apps import KnobLab``).
"""

from __future__ import annotations

from .explorer import LatentExplorer
from .knob_lab import KnobLab
from .scrubber import TactileScrubber
from .stepper import PolicyStepper

__all__ = ["KnobLab", "LatentExplorer", "PolicyStepper", "TactileScrubber"]
