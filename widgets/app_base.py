"""What every app shares: figure widgets that follow the output's width, in-place redraws, display.

Used by `apps` and `explorer`.
"""

from __future__ import annotations

import threading

import ipywidgets as W
import plotly.graph_objects as go

from .plotly_bundle import SharedBundleFigureWidget

RESIZE_AGAIN_S: tuple[float, ...] | None = (1.0, 3.0, 6.0, 12.0, 20.0, 30.0, 45.0)
"""A view's first frame is answered at once and again after each of these delays, in seconds
(None: once).

On a busy machine the first answer can reach a view before JupyterLab has laid
its output out (seen in the live tests: a figure left at 700 px after the 10 s answer, with two test workers
and a training job on 2 cores); a later one finds it in place. 30 and 45 s were added after one
CI run of the suite left a KnobLab figure at 700 px past the 20 s answer. Each view now also
refits itself in the page whenever its width changes (`plotly_bundle.ESM`'s ``ResizeObserver``),
which needs no answer at all; these stay for a page where that cannot run.
"""


def figure_widget(fig: go.Figure | None = None, **layout) -> go.FigureWidget:
    """A ``FigureWidget`` as wide as the cell's output, whatever the figure's ``height``.

    It is a `SharedBundleFigureWidget`: plotly's 5 MB front end is loaded once per
    page, not once per figure, so the figure's model initialises in time even on a
    busy machine (see `plotly_bundle`).

    plotly's widget draws its first frame before JupyterLab has put it in the
    page, so without this it stays at plotly's default 700 px. The figure has
    no ``width`` (``autosize``), its config is ``responsive`` (it follows the
    window), and when a view reports its first frame (the trace deltas every
    view sends after drawing, tagged with the last edit it has seen: a new
    view repeats a tag already seen, an update brings a new one) the widget
    asks the views to autosize again, now that they are in the page (and again
    after each of `RESIZE_AGAIN_S`). Updates cost no extra message.

    Args:
        fig: the figure to start from (default: empty).
        **layout: layout properties to set (e.g. ``height=300``).
    """
    widget = SharedBundleFigureWidget(fig)
    widget.update_layout(autosize=True, width=None, **layout)
    widget._config = {**(widget._config or {}), "responsive": True}
    seen: set = set()

    def resize(change) -> None:
        msg = change["new"]
        if not msg:
            return
        tag = msg.get("trace_edit_id")
        if not seen or tag in seen:  # the first frame ever, or a new view of edits already drawn
            widget._send_relayout_msg({"autosize": True})
            for delay in RESIZE_AGAIN_S or ():
                timer = threading.Timer(delay, widget._send_relayout_msg, args=({"autosize": True},))
                timer.daemon = True
                timer.start()
        seen.add(tag)

    widget.observe(resize, names="_js2py_traceDeltas")
    return widget


def replace_figure(widget: go.FigureWidget, fig: go.Figure) -> None:
    """Swap the traces and layout of a ``FigureWidget`` for those of ``fig``, in place.

    The widget keeps following the output's width (``fig``'s ``width``, if any, is dropped).
    """
    with widget.batch_update():
        widget.data = []
        widget.add_traces(list(fig.data))
        widget.layout = fig.layout
        widget.layout.width, widget.layout.autosize = None, True


class App:
    """Base of the apps: ``widget`` is the whole layout; an app left as a cell's value displays it."""

    widget: W.Widget

    def _ipython_display_(self):  # noqa: D401 - IPython hook
        from IPython.display import display

        display(self.widget)
