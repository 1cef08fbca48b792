"""MkDocs hook: the tutorial notebooks, taken from ``notebooks/`` where they live.

The jupytext percent scripts ``notebooks/NN_name.py`` are the one source of the
tutorials. This hook adds every one that exists to the build as
``tutorials/NN_name.py`` (mkdocs-jupyter then executes and renders it) and to the
nav under "Tutorials", so a notebook that is still being written is simply not
there yet, and a notebook that fails to run fails the build.

It also:

* keys mkdocs-jupyter's cache by budget (``CI`` set = smoke, as the notebooks
  read it) and by a hash of the library, so a cached page is never stale and a
  smoke run never stands in for a full one; ``HC_DOCS_CACHE=off`` disables it,
  ``HC_DOCS_CACHE=DIR`` moves it;
* renders the tutorials index (``<!-- hc:tutorials -->``);
* cleans the executed HTML for an offline static site: drops the MathJax that
  plotly's ``notebook`` renderer requests from a CDN (the site serves its own),
  the ipywidgets loader (a CDN script; widgets need a kernel) and the widget
  state, and puts a note where each live widget was.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files

log = logging.getLogger("mkdocs.hooks.tutorials")

REPO = Path(__file__).resolve().parents[2]
#: Where the tutorial sources live (``HC_DOCS_NOTEBOOKS`` points elsewhere, e.g. for a test).
NOTEBOOKS = Path(os.environ.get("HC_DOCS_NOTEBOOKS") or REPO / "notebooks")
PATTERN = re.compile(r"^(\d\d)_[a-z0-9_]+\.py$")
DEST = "tutorials"
#: The planned series; ones not written yet are listed as "coming".
PLANNED = {
    "01_simulator_and_data": "the simulator and the data",
    "02_elbo_training": "training the deep POMDP on the ELBO",
    "03_latent_space": "the latent space and t-SNE of successful vs failed paths",
    "04_offline_q_learning": "offline deep Q-learning (Algorithm 1)",
    "05_closed_loop": "closed-loop evaluation and the paper's tables",
    "06_viewer": "the 3D viewer",
    "07_your_own_recordings": "your own tactile recordings: import, continuous actions, normalisation",
}
#: Library sources whose change invalidates cached notebook pages.
LIBRARY = ("haptic_click", "widgets")


def notebooks() -> list[Path]:
    """The tutorial sources that exist now, in order."""
    if not NOTEBOOKS.is_dir():
        return []
    return sorted(p for p in NOTEBOOKS.iterdir() if PATTERN.match(p.name))


def _library_hash() -> str:
    h = hashlib.sha256()
    for top in LIBRARY:
        for p in sorted((REPO / top).rglob("*.py")):
            h.update(str(p.relative_to(REPO)).encode())
            h.update(p.read_bytes())
    for p in sorted((REPO / "datasets").glob("*/manifest.json")):
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def _mode() -> str:
    return "smoke" if "CI" in os.environ else "full"


def on_config(config):
    # 1. the nav: append the existing notebooks to the "Tutorials" section
    section = next(
        (item["Tutorials"] for item in config.nav or [] if isinstance(item, dict) and "Tutorials" in item), None
    )
    if not isinstance(section, list):
        raise PluginError("mkdocs.yml: the nav needs a 'Tutorials:' section (a list)")
    section[:] = [e for e in section if not str(e).startswith(f"{DEST}/0")]
    section.extend(f"{DEST}/{p.name}" for p in notebooks())

    # 2. the cache of executed notebooks
    plugin = config.plugins.get("mkdocs-jupyter")
    if plugin is None:
        raise PluginError("mkdocs.yml: the mkdocs-jupyter plugin is required")
    where = os.environ.get("HC_DOCS_CACHE", "")
    if where.lower() in ("off", "0", "false", "no"):
        plugin.config["cache"] = False
    else:
        base = Path(where) if where else REPO / ".cache" / "mkdocs-jupyter"
        plugin.config["cache_dir"] = str(base / f"{_mode()}-{_library_hash()}")
    log.info(
        "tutorials: %d notebook(s), %s budget, cache %s",
        len(notebooks()),
        _mode(),
        plugin.config["cache_dir"] if plugin.config["cache"] else "off",
    )
    return config


@event_priority(100)  # before mkdocs-jupyter wraps the notebook files
def on_files(files: Files, config) -> Files:
    for p in notebooks():
        uri = f"{DEST}/{p.name}"
        if files.get_file_from_path(uri) is not None:
            raise PluginError(f"docs/{uri} would shadow notebooks/{p.name}: keep one source")
        files.append(File.generated(config, uri, abs_src_path=str(p)))
    return files


def on_nav(nav, config, files):
    """Point mkdocs-jupyter's wrapped files back at their sources.

    mkdocs-jupyter wraps each notebook ``File`` in its own ``NotebookFile``, which
    recomputes ``abs_src_path`` from ``src_dir`` (``None`` for a file added by a
    hook) instead of asking the wrapped file, so it is set again here, before
    any page is read.
    """
    for p in notebooks():
        f = files.get_file_from_path(f"{DEST}/{p.name}")
        if f is not None and f.abs_src_path is None:
            f.abs_src_path = str(p)
    return nav


def on_serve(server, config, builder):
    server.watch(str(NOTEBOOKS))
    for top in LIBRARY:
        server.watch(str(REPO / top))
    return server


def on_post_build(config):
    """Drop caches of older library versions of this budget."""
    plugin = config.plugins.get("mkdocs-jupyter")
    if plugin is None or not plugin.config["cache"]:
        return
    current = Path(plugin.config["cache_dir"])
    for old in current.parent.glob(f"{_mode()}-*"):
        if old != current and old.is_dir():
            for f in old.glob("*.json"):
                f.unlink()
            try:
                old.rmdir()
            except OSError:
                pass


# --- the tutorials index --------------------------------------------------------------------------


def _first_markdown(path: Path) -> tuple[str, str]:
    """(title, first paragraph) of a notebook's opening markdown cell."""
    import jupytext

    nb = jupytext.read(path)
    for cell in nb.cells:
        if cell.cell_type != "markdown":
            continue
        lines = cell.source.strip().splitlines()
        title = next((ln[2:].strip() for ln in lines if ln.startswith("# ")), path.stem)
        body = [ln for ln in lines if not ln.startswith("#")]
        para = " ".join("\n".join(body).strip().split("\n\n")[0].split())
        para = re.sub(r"^\*\*What this notebook teaches\.?\*\*\s*", "", para)
        if para.endswith(":") and ". " in para:  # "... rely on:" introduces a list: drop it
            para = para[: para.rindex(". ") + 1]
        return title, re.sub(r"\$\$(.+?)\$\$", r"$\1$", para)  # a one-line summary: inline math
    return path.stem, ""


def _index_markdown() -> str:
    rows, present = [], {p.stem: p for p in notebooks()}
    for stem in sorted(set(PLANNED) | set(present)):
        if stem in present:
            title, para = _first_markdown(present[stem])
            rows.append(f"- [**{title}**]({stem}.py)" + (f": {para}" if para else ""))
        else:
            rows.append(f"- *{stem}*: {PLANNED[stem]} (being written)")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if "<!-- hc:tutorials -->" in markdown:
        markdown = markdown.replace("<!-- hc:tutorials -->", _index_markdown())
    return markdown


# --- executed notebook HTML, made static and offline ----------------------------------------------

_CDN_MATHJAX = re.compile(r'<script[^>]*\ssrc="https?://[^"]*mathjax[^"]*"[^>]*>\s*</script>', re.I)
_EMPTY_SRC = re.compile(r'<script src="">\s*</script>')
_MATHJAX2_CONFIG = re.compile(r'<script type="text/x-mathjax-config">.*?</script>', re.S)
_WIDGET_LOADER = re.compile(r"<script>\s*\(function\(\) \{\s*function addWidgetsRenderer\(\).*?</script>", re.S)
_WIDGET_STATE = re.compile(r'<script type="application/vnd\.jupyter\.widget-state\+json">.*?</script>', re.S)
_WIDGET_VIEW = re.compile(r'<script type="application/vnd\.jupyter\.widget-view\+json">.*?</script>', re.S)
WIDGET_NOTE = (
    '<div class="admonition note hc-widget-note"><p class="admonition-title">'
    "Interactive widget</p><p>This cell shows a live ipywidgets app: run the notebook "
    "in Jupyter to use it. The static figure next to it shows the same view.</p></div>"
)


def is_tutorial(page) -> bool:
    return page.file.src_uri.startswith(f"{DEST}/") and page.file.src_uri.endswith(".py")


def clean_notebook_html(html: str) -> str:
    """Strip the CDN and widget scripts from mkdocs-jupyter's output (see module docstring)."""
    html = _CDN_MATHJAX.sub("", html)
    html = _EMPTY_SRC.sub("", html)
    html = _MATHJAX2_CONFIG.sub("", html)
    html = _WIDGET_LOADER.sub("", html)
    html = _WIDGET_STATE.sub("", html)
    return _WIDGET_VIEW.sub(WIDGET_NOTE, html)


_CELL = re.compile(r'(?=<div class="jp-Cell )')
_STATIC = ("plotly-graph-div", "<img ", "<svg ")


def widgets_without_static_view(html: str) -> list[int]:
    """Code cells (1-based) that show a live widget with no static figure in them or beside them.

    "Beside" is the code cell just before or just after; a static figure is a plotly
    div, an image or an SVG.
    """
    cells = [c for c in _CELL.split(html) if c.startswith('<div class="jp-Cell jp-CodeCell')]
    static = [any(s in c for s in _STATIC) for c in cells]
    return [
        i + 1
        for i, c in enumerate(cells)
        if "application/vnd.jupyter.widget-view+json" in c
        and not any(static[j] for j in (i - 1, i, i + 1) if 0 <= j < len(cells))
    ]


def on_page_content(html: str, page, config, files) -> str:
    if not is_tutorial(page):
        return html
    for cell in widgets_without_static_view(html):
        log.warning(
            "%s: code cell %d shows an ipywidgets app with no static figure next to it "
            "(a plotly figure in that cell or the one before or after); the built page "
            "would show only a note",
            page.file.src_uri,
            cell,
        )
    return clean_notebook_html(html)
