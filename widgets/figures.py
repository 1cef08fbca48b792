"""Plotly figures of every plot the notebooks and docs use (data in, ``go.Figure`` out), in one module.

The figures live in one module per kind and are re-exported here, so
``haptic_click.widgets.figures`` holds them all: the episodes' tactile signals and
normalisation (`tactile_figures`), the failure gallery (`failure_figures`), the knobs
(`sim_figures`) and fingertips (`fingertip_figures`), the models' ELBO terms,
predictions and prediction errors (`model_figures`), the latent paths (`latent_figures`)
and probes (`probe_figures`), the Q-values along an episode (`q_value_figures`) and the
success rates (`result_figures`); the figures of Q-learning are in `control_figures`.
Every function is pure: it reads its arguments and returns a new figure whose traces
are named as its docstring says (tests and apps find them by name).

Call `setup_notebook_plotly` once at the top of a notebook, so the
figures render offline and in the built docs.
"""

from __future__ import annotations

import re

import plotly.io as pio
from plotly.io.base_renderers import NotebookRenderer

from .failure_figures import failure_examples, failure_gallery_figure
from .fingertip_figures import fingertip_figure, fingertip_geometry, update_fingertip_figure
from .latent_figures import path_hover, tsne_figure, tsne_panels
from .model_figures import elbo_figure, prediction_error_bars, prediction_error_table, prediction_figure
from .probe_figures import clicked_probe_figure, probe_figure
from .q_value_figures import q_values_figure
from .result_figures import success_rate_figure
from .sim_figures import detent_curve, detent_torque_figure, nominal_knob_params
from .style import TEMPLATE
from .tactile_figures import normalisation_figure, tactile_figure

__all__ = [
    "OfflineNotebookRenderer",
    "clicked_probe_figure",
    "detent_curve",
    "detent_torque_figure",
    "elbo_figure",
    "failure_examples",
    "failure_gallery_figure",
    "fingertip_figure",
    "fingertip_geometry",
    "nominal_knob_params",
    "normalisation_figure",
    "path_hover",
    "prediction_error_bars",
    "prediction_error_table",
    "prediction_figure",
    "probe_figure",
    "q_values_figure",
    "setup_notebook_plotly",
    "success_rate_figure",
    "tactile_figure",
    "tsne_figure",
    "tsne_panels",
    "update_fingertip_figure",
]

_MATHJAX_CDN = re.compile(r'<script src="https?://[^"]*mathjax[^"]*"></script>', re.IGNORECASE)


class OfflineNotebookRenderer(NotebookRenderer):
    """plotly's ``"notebook"`` renderer, minus the MathJax ``<script src=...cdn...>`` of every figure.

    The stock renderer embeds plotly.js once (offline) but still adds a
    MathJax script from a CDN to each figure; in a page viewed offline or
    behind a firewall that synchronous script can stall rendering. Our
    figures use no LaTeX, so the tag is dropped.
    """

    def to_mimebundle(self, fig_dict):
        bundle = super().to_mimebundle(fig_dict)
        bundle["text/html"] = _MATHJAX_CDN.sub("", bundle["text/html"])
        return bundle


def setup_notebook_plotly(renderer: str = "notebook", template: str = TEMPLATE) -> None:
    """Make ``fig.show()`` render offline, in Jupyter and in the built docs.

    With ``"notebook"`` (the default), plotly.js is embedded once in the
    output of the cell that calls this function and every later figure uses
    it: pages render without internet (``"notebook_connected"`` would fetch
    plotly.js from a CDN) and the executed notebook carries everything a
    static page needs. The ``"notebook"`` entry of plotly's registry is
    replaced by `OfflineNotebookRenderer`, which also drops the
    MathJax CDN tag plotly adds to each figure. Keep the output of this cell
    in the built page: without it the figures are blank.

    Args:
        renderer: plotly renderer name.
        template: default plotly template.
    """
    if renderer == "notebook" and not isinstance(pio.renderers["notebook"], OfflineNotebookRenderer):
        pio.renderers["notebook"] = OfflineNotebookRenderer(connected=False)
    pio.templates.default = template
    pio.renderers.default = renderer
