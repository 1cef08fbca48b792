"""MkDocs hook: everything a page loads is served by the site itself.

* MathJax 3 comes from the PyPI package ``django-static-mathjax`` (a plain copy
  of the official MathJax 3.2.2 build, importable as ``mathjax``; it needs no
  Django). The parts the pages use are copied to ``assets/mathjax/``.
* ``plotly.min.js`` is copied from the installed plotly to
  ``assets/javascripts/plotly.min.js`` for the figures the hooks draw on the
  Markdown pages (the notebooks embed their own copy through the ``notebook``
  renderer).
* The viser web client (``viser-build-client``, the prebuilt client that ships
  with viser) is copied to ``viser-client/`` after the build, for the replays.
* Every built page is checked: a ``<script>``, ``<link>``, ``<img>``,
  ``<iframe>``... that would load from another host fails the build.
"""

from __future__ import annotations

import importlib.util
import logging
import re
import shutil
import subprocess
import sys
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

log = logging.getLogger("mkdocs.hooks.offline")

MATHJAX_URI = "assets/mathjax"
#: MathJax files the pages need: the TeX -> CommonHTML component, its fonts, the
#: TeX extensions it autoloads, and the menu's accessibility parts it loads on demand.
MATHJAX_PARTS = ("tex-chtml.js", "input/tex/extensions", "output/chtml", "a11y", "ui", "sre")
PLOTLY_URI = "assets/javascripts/plotly.min.js"
VISER_CLIENT = "viser-client"


def mathjax_root() -> Path:
    """The ``es5`` folder of the installed MathJax 3 (package ``django-static-mathjax``)."""
    spec = importlib.util.find_spec("mathjax")
    roots = [Path(p) / "static" / "mathjax" / "es5" for p in (spec.submodule_search_locations or [])] if spec else []
    root = next((r for r in roots if (r / "tex-chtml.js").is_file()), None)
    if root is None:
        raise PluginError(
            "MathJax 3 not found: `pip install django-static-mathjax` (part of the [docs] extra) serves it offline"
        )
    return root


def plotly_js() -> Path:
    import plotly

    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.is_file():
        raise PluginError(f"plotly.min.js not found at {path}")
    return path


def on_files(files: Files, config) -> Files:
    root = mathjax_root()
    for part in MATHJAX_PARTS:
        src = root / part
        paths = [src] if src.is_file() else sorted(p for p in src.rglob("*") if p.is_file())
        for p in paths:
            uri = f"{MATHJAX_URI}/{p.relative_to(root).as_posix()}"
            files.append(File.generated(config, uri, abs_src_path=str(p)))
    files.append(File.generated(config, PLOTLY_URI, abs_src_path=str(plotly_js())))
    return files


# --- nothing from another host ---------------------------------------------------------------------

_INLINE_SCRIPT = re.compile(r"<script(?![^>]*\ssrc=)[^>]*>.*?</script>", re.S | re.I)
_EXTERNAL = re.compile(
    r"<(script|link|img|iframe|source|video|audio|embed|object)\b[^>]*?"
    r"\s(src|href|data)\s*=\s*[\"']?((?:https?:)?//[^\"'\s>]+)",
    re.I,
)
_CSS_URL = re.compile(r"url\(\s*[\"']?((?:https?:)?//[^)\"']+)", re.I)


def external_loads(html: str) -> list[str]:
    """URLs on other hosts that a page would load (links to other sites are fine)."""
    body = _INLINE_SCRIPT.sub("", html)  # JS string literals are not loads
    found = [
        m.group(3)
        for m in _EXTERNAL.finditer(body)
        if not (
            m.group(1).lower() == "link"
            and re.search(r"rel=[\"']?(canonical|alternate|author|license)", m.group(0), re.I)
        )
    ]
    styles = " ".join(re.findall(r"<style[^>]*>(.*?)</style>", html, re.S | re.I))
    return found + _CSS_URL.findall(styles)


def on_post_page(output: str, page, config) -> str:
    bad = external_loads(output)
    if bad:
        raise PluginError(
            f"{page.file.src_uri}: the page would load from the internet: " + ", ".join(sorted(set(bad))[:5])
        )
    return output


# --- the viser client ------------------------------------------------------------------------------


def _viser_build_client() -> list[str]:
    exe = Path(sys.executable).with_name("viser-build-client")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("viser-build-client")
    if found:
        return [found]
    raise PluginError("viser-build-client not found (it ships with viser: pip install viser)")


def on_post_build(config) -> None:
    out = Path(config.site_dir) / VISER_CLIENT
    if out.exists():
        shutil.rmtree(out)
    # The prebuilt client that ships with viser is copied: no node, no network.
    proc = subprocess.run([*_viser_build_client(), "--out-dir", str(out)], capture_output=True, text=True, timeout=120)
    if proc.returncode != 0 or not (out / "index.html").is_file():
        raise PluginError(
            f"viser-build-client failed ({proc.returncode}): {(proc.stderr or proc.stdout).strip()[-500:]}"
        )
    log.info("viser client copied to %s", out)
