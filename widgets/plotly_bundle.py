"""plotly's ``FigureWidget`` with its 5 MB front end loaded once per page, not once per figure.

plotly 7's ``go.FigureWidget`` is an anywidget whose ``_esm`` is plotly's whole
widget bundle (``plotly/package_data/widgetbundle.js``, about 5 MB): every figure
sends it to the page and the page imports it afresh for each. anywidget 0.11 gives
a model 2 s to initialise (import its ``_esm``, run its ``initialize``); when the
import takes longer (a busy machine, a notebook with many figures) it fails the
model for good ("[anywidget] Failed to initialize model.") and drops every later
kernel message to it: the figure stays at plotly's default 700 px and stops updating.

`SharedBundleFigureWidget` sends instead the tiny ES module `ESM`. The bundle goes
to the page once per kernel, as a trait of one `BundleSource` widget that every
figure refers to, and is imported once per page (kept on ``globalThis`` under its
SHA-256) by whichever figure asks first. A figure's ``initialize`` returns at once:
until the bundle is in, the changes plotly's own model listens to are kept, in
order, and handed to plotly's ``initialize`` when it runs; views wait for it and
are plotly's own views. The traits, the messages in both directions and the Python
API are those of ``go.FigureWidget``. Each view also watches its own width (a
``ResizeObserver``) and refits its figure when JupyterLab lays the output out or
the panel changes width, with plotly's own handler of ``config.responsive``; a
width seen before plotly has drawn the graph (no handler yet) is tried again every
250 ms for up to 30 s, not dropped.
"""

from __future__ import annotations

import hashlib
import json

import ipywidgets as W
import plotly.graph_objects as go
import traitlets as t
from plotly.basewidget import BaseFigureWidget

MODEL_EVENTS = (
    "_widget_data",
    "_widget_layout",
    *sorted(name for name in BaseFigureWidget.class_trait_names(sync=True) if name.startswith("_py2js_")),
)
"""The traits plotly's front-end model listens to (it mirrors their changes in the figure's data
and layout): their changes wait for the bundle, in order."""

ESM = """\
// plotly's FigureWidget; plotly's bundle imported once per page (haptic_click.widgets.plotly_bundle)
const MODEL_EVENTS = __MODEL_EVENTS__;
const BUNDLES = (globalThis[Symbol.for("haptic_click.plotly_bundles")] ??= new Map());  // sha256 -> module

async function importBundle(model) {
  const ref = model.get("_bundle_source");  // "IPY_MODEL_<id>" of the kernel's BundleSource
  const source = await model.widget_manager.get_model(ref.slice("IPY_MODEL_".length));
  const key = source.get("sha256");
  if (!BUNDLES.has(key)) {
    const url = URL.createObjectURL(new Blob([source.get("code")], { type: "text/javascript" }));
    const loading = import(url).finally(() => URL.revokeObjectURL(url));
    loading.catch(() => BUNDLES.delete(key));  // the next figure tries again
    BUNDLES.set(key, loading);
  }
  return BUNDLES.get(key);
}

const WIDTHS = new WeakMap();  // view element -> the width its figure was last fitted to
const RETRY_MS = 250, RETRIES = 120;  // a view laid out before plotly drew its graph: tried again for 30 s

function followWidth(el, tries = RETRIES) {
  // a new width (not 0: not laid out yet): plotly's own responsive handler refits the figure
  const width = Math.round(el.getBoundingClientRect().width);
  if (!width || WIDTHS.get(el) === width) return;
  const graph = el.querySelector(".js-plotly-plot");
  if (!graph?._responsiveChartHandler) {  // not drawn yet: this width is still to fit
    if (tries > 0) setTimeout(() => followWidth(el, tries - 1), RETRY_MS);
    return;
  }
  WIDTHS.set(el, width);
  graph._responsiveChartHandler();
}

export default () => {
  let plotly;  // plotly's widget of this model, {initialize, render}, once the bundle is in
  let ready;  // settled when plotly's initialize has run
  return {
    initialize({ model, ...rest }) {
      // until then, each change plotly's model listens to is kept with the model as it was
      const before = new Map(MODEL_EVENTS.map((name) => [name, model.get(name)]));
      const kept = [];
      const keepers = MODEL_EVENTS.map((name) => [`change:${name}`, () => kept.push([name, model.get(name)])]);
      for (const [event, keep] of keepers) model.on(event, keep);
      ready = importBundle(model).then(async (mod) => {
        plotly = typeof mod.default === "function" ? await mod.default() : mod.default;
        const listeners = new Map();
        let replaying = before;  // what plotly's model reads while it is fed the kept changes
        const proxy = {
          ...model,
          get: (name) => (replaying.has(name) ? replaying.get(name) : model.get(name)),
          on(event, callback) {
            if (!listeners.has(event)) listeners.set(event, []);
            listeners.get(event).push(callback);
            model.on(event, callback);
          },
        };
        const done = plotly.initialize?.({ model: proxy, ...rest });  // plotly's registers its listeners at once
        for (const [event, keep] of keepers) model.off(event, keep);
        for (const [name, value] of kept) {
          replaying.set(name, value);
          for (const callback of listeners.get(`change:${name}`) ?? []) callback();
        }
        replaying = new Map();  // from now on the model itself
        proxy.on = model.on;  // and the views' listeners need no record
        await done;
      });
      ready.catch((error) => console.error("[haptic_click] plotly's widget bundle did not load:", error));
    },
    async render(view) {
      await ready;
      if (view.signal?.aborted) return;
      const cleanup = await plotly.render(view);
      // the view follows its own width: JupyterLab may lay the output out after the first frame
      const observer = typeof ResizeObserver === "function" ? new ResizeObserver(() => followWidth(view.el)) : null;
      observer?.observe(view.el);
      return () => {
        observer?.disconnect();
        if (typeof cleanup === "function") cleanup();
      };
    },
  };
};
""".replace("__MODEL_EVENTS__", json.dumps(MODEL_EVENTS))
"""The ES module of every `SharedBundleFigureWidget` (a few kB): imports plotly's bundle once per page
and hands each model and view to plotly's own ``initialize`` and ``render``."""


class BundleSource(W.Widget):
    """plotly's widget bundle and its SHA-256, sent to the page once per kernel (no view)."""

    code = t.Unicode().tag(sync=True)
    sha256 = t.Unicode().tag(sync=True)

    def __repr__(self) -> str:  # not the 5 MB of code
        return f"BundleSource(sha256={self.sha256[:12]}...)"


_SOURCE: BundleSource | None = None


def bundle_source() -> BundleSource:
    """The kernel's `BundleSource` of plotly's bundle (made on first use, again if it was closed)."""
    global _SOURCE
    if _SOURCE is None or _SOURCE.comm is None:
        code = str(BaseFigureWidget._esm)  # what go.FigureWidget sends with every figure
        _SOURCE = BundleSource(code=code, sha256=hashlib.sha256(code.encode()).hexdigest())
    return _SOURCE


class SharedBundleFigureWidget(go.FigureWidget):
    """A ``go.FigureWidget`` whose front end is plotly's, imported once per page (see the module)."""

    _esm = ESM
    _bundle_source = t.Instance(BundleSource).tag(sync=True, **W.widget_serialization)

    @t.default("_bundle_source")
    def _default_bundle_source(self) -> BundleSource:
        return bundle_source()  # read when the widget opens its comm, so the source's opens first
