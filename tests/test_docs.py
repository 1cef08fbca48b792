"""The docs site: the hooks' logic, ``mkdocs build --strict``, and the built pages in Chromium.

The site is built once per test session (shared by the pytest-xdist workers through a
file lock) with the notebooks at their smoke budget (``CI=1``) and no notebook cache,
so every tutorial really runs. The browser tests serve the built site on 127.0.0.1
and load each page in headless Chromium (``tests/browser.py``): no failed request, no
JS exception, and the content actually drawn (plotly plots, MathJax, the viser client).
"""

from __future__ import annotations

import fcntl
import importlib.util
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from browser import Chromium, StaticServer, chromium_path

REPO = Path(__file__).resolve().parents[1]
HOOKS = REPO / "docs" / "hooks"
NOTEBOOKS = sorted(p for p in (REPO / "notebooks").glob("[0-9][0-9]_*.py"))
BUILD_TIMEOUT = 600  # s; the whole build normally takes well under 2 minutes (smoke budget)

pytestmark = pytest.mark.slow


def _hook(name: str):
    spec = importlib.util.spec_from_file_location(f"hc_docs_{name}", HOOKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --- the hooks, without a build ---------------------------------------------------------------------


def test_offline_guard_finds_loads_from_other_hosts():
    external_loads = _hook("offline").external_loads
    page = """
        <script src="../assets/javascripts/bundle.js"></script>
        <script>var s = '<img src="https://tiles.example.org/a.png">';</script>
        <a href="https://arxiv.org/abs/1705.06243">the paper</a>
        <script src="https://cdn.example.org/mathjax.js"></script>
        <link rel="stylesheet" href="//fonts.example.org/css">
        <iframe src="../viser-client/?playbackPath=../replays/a.viser"></iframe>
        <style>@font-face { src: url(https://fonts.example.org/f.woff2) }</style>
    """
    assert external_loads(page) == [
        "https://cdn.example.org/mathjax.js",
        "//fonts.example.org/css",
        "https://fonts.example.org/f.woff2",
    ]


def test_notebook_html_is_cleaned_of_cdn_and_widget_scripts():
    tutorials = _hook("tutorials")
    html = (
        '<script src=""> </script>\n<script type="text/x-mathjax-config">init()</script>\n'
        "<script>\n(function() {\n  function addWidgetsRenderer() { var s = "
        "'https://unpkg.com/@jupyter-widgets/html-manager@*/dist/embed-amd.js'; }\n}());\n</script>\n"
        '<div><script src="https://cdnjs.cloudflare.com/ajax/libs/mathjax/3.2.2/es5/tex-svg.min.js">'
        "</script><div class='plotly-graph-div'></div></div>\n"
        '<script type="application/vnd.jupyter.widget-view+json">{"model_id": "1"}</script>\n'
        '<script type="application/vnd.jupyter.widget-state+json">{"state": {}}</script>'
    )
    out = tutorials.clean_notebook_html(html)
    assert "http" not in out and "x-mathjax-config" not in out and 'src=""' not in out
    assert "widget-state" not in out and out.count("Interactive widget") == 1
    assert "plotly-graph-div" in out


def test_widget_without_static_figure_is_found():
    find = _hook("tutorials").widgets_without_static_view
    view = '<script type="application/vnd.jupyter.widget-view+json">{}</script>'
    cell = '<div class="jp-Cell jp-CodeCell jp-Notebook-cell">{}</div>'
    md = '<div class="jp-Cell jp-MarkdownCell jp-Notebook-cell">text</div>'
    figure = '<div class="plotly-graph-div"></div>'
    assert find(cell.format(view) + md + cell.format(figure)) == []  # the next code cell
    assert find(cell.format(figure) + cell.format(view)) == []  # the code cell before
    assert find(cell.format(view) + cell.format("text") + cell.format(figure)) == [1]


def test_benchmark_json_renders_as_tables(tmp_path):
    pages = _hook("pages")
    path = tmp_path / "demo.json"
    path.write_text(
        json.dumps(
            {
                "benchmark": "demo",
                "wall_s": 1.23456,
                "ok": True,
                "models": {"ours": {"epoch_s": 0.4, "n": 3}, "lstm": {"epoch_s": 0.1}},
            }
        )
    )
    md = pages.benchmark_section(path)
    assert "| `wall_s` | 1.235 |" in md and "| `ok` | True |" in md
    assert "| models | `epoch_s` | `n` |" in md and "| `lstm` | 0.1 |  |" in md


def test_include_marker_takes_repository_files_only():
    pages = _hook("pages")
    md = pages.on_page_markdown("<!-- hc:include datasets/knobs-v2/README.md -->", None, None, None)
    assert md.startswith("# knobs-v2")
    for bad in ("../etc/passwd", "datasets/missing.md"):
        with pytest.raises(pages.PluginError):
            pages.on_page_markdown(f"<!-- hc:include {bad} -->", None, None, None)


def test_results_page_falls_back_to_the_newest_run(tmp_path, monkeypatch):
    results = _hook("results")
    monkeypatch.setattr(results, "TABLES", tmp_path / "docs" / "tables.md")
    monkeypatch.setattr(results, "RUNS", tmp_path / "runs")
    assert "No results yet" in results.results_markdown()
    for age, name in ((100, "old"), (0, "new")):
        tables = tmp_path / "runs" / name / "tables.md"
        tables.parent.mkdir(parents=True)
        tables.write_text(f"# Tables {name}\n\n| a |\n|---|\n")
        os.utime(tables, (time.time() - age, time.time() - age))
    monkeypatch.setattr(results, "REPO", tmp_path)
    md = results.results_markdown()
    assert "runs/new" in md and "## Tables new" in md
    assert results.copy_tables() == results.TABLES
    assert results.results_markdown().startswith("## Tables new")


# --- the build -------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def built_site(tmp_path_factory) -> Path:
    """Build the site once for the whole session (all xdist workers) and return its folder."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    site, record = root / "docs-site", root / "docs-site.json"
    with open(root / "docs-site.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not record.exists():
            env = {k: v for k, v in os.environ.items() if k != "HC_DOCS_NOTEBOOKS"}
            env.update(CI="1", HC_DOCS_CACHE="off", NO_MKDOCS_2_WARNING="1")
            start = time.monotonic()
            proc = subprocess.run(
                [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(REPO / "mkdocs.yml"), "-d", str(site)],
                cwd=REPO,
                env=env,
                capture_output=True,
                text=True,
                timeout=BUILD_TIMEOUT,
            )
            record.write_text(
                json.dumps(
                    {
                        "returncode": proc.returncode,
                        "seconds": time.monotonic() - start,
                        "log": proc.stdout + proc.stderr,
                    }
                )
            )
    built = json.loads(record.read_text())
    if built["returncode"] != 0:
        log = built["log"]
        problems = re.findall(r"^(?:WARNING|ERROR)\b.*(?:\n[ \t]+\S.*)*", log, re.M)
        pytest.fail(
            f"mkdocs build --strict failed ({built['returncode']}):\n"
            + "\n".join(problems[:30])
            + "\n--- log tail ---\n"
            + log[-4000:]
        )
    return site


def test_docs_build_strict(built_site):
    expected = [
        "index.html",
        "getting-started/index.html",
        "dataset/index.html",
        "concepts/pomdp/index.html",
        "concepts/elbo/index.html",
        "concepts/qlearning/index.html",
        "tutorials/index.html",
        "results/index.html",
        "benchmarks/index.html",
        "replays/index.html",
        "api/index.html",
        "assets/mathjax/tex-chtml.js",
        "assets/javascripts/plotly.min.js",
        "viser-client/index.html",
    ]
    missing = [p for p in expected if not (built_site / p).is_file()]
    assert not missing, f"missing from the site: {missing}"
    assert list((built_site / "assets/mathjax/output/chtml/fonts/woff-v2").glob("*.woff"))
    assert list((built_site / "replays").glob("*.viser")), "no .viser recording in the site"
    for nb in NOTEBOOKS:
        page = built_site / "tutorials" / nb.stem / "index.html"
        assert page.is_file(), f"{nb.name} has no page"
        html = page.read_text()
        assert "jp-Notebook" in html and "jp-OutputArea" in html, f"{nb.name} rendered no outputs"
        assert (page.parent / nb.name).is_file(), f"{nb.name}: its source is not downloadable"
    bench = (built_site / "benchmarks" / "index.html").read_text()
    for result in (REPO / "bench" / "results").glob("*.json"):
        assert f'id="{result.stem}"' in bench, f"bench/results/{result.name} is not shown"
    external_loads = _hook("offline").external_loads
    loads = {
        str(p.relative_to(built_site)): external_loads(p.read_text())
        for p in built_site.rglob("*.html")
        if p.parent.name != "viser-client"
    }
    assert not {k: v for k, v in loads.items() if v}, "pages load from the internet"


# --- the pages in a browser -------------------------------------------------------------------------

PLOTS = "document.querySelectorAll('.js-plotly-plot').length"
MATH = "document.querySelectorAll('mjx-container').length"
REPLAY = (
    "(() => { const f = document.querySelector('iframe.hc-replay');"
    " const d = f && f.contentDocument; if (!d || !d.querySelector('canvas')) return false;"
    " return f.contentWindow.performance.getEntriesByType('resource')"
    ".some(e => e.name.endsWith('.viser')); })()"
)
PAGES = [
    pytest.param("", f"{PLOTS} > 0 && {MATH} > 0", id="home"),
    pytest.param("concepts/elbo/", f"{MATH} > 10", id="concepts-elbo"),
    pytest.param("replays/", REPLAY, id="replays"),
]
PAGES += [pytest.param(f"tutorials/{nb.stem}/", f"{PLOTS} > 0", id=f"tutorial-{nb.stem}") for nb in NOTEBOOKS] or [
    pytest.param("tutorials/", "true", id="tutorials", marks=pytest.mark.skip(reason="no notebooks in notebooks/ yet"))
]


@pytest.fixture(scope="session")
def site_server(built_site):
    with StaticServer(built_site) as server:
        yield server


@pytest.fixture(scope="session")
def chromium():
    if chromium_path() is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    with Chromium() as browser:
        yield browser


@pytest.mark.browser
@pytest.mark.skipif(chromium_path() is None, reason="chromium is not installed (apt-get install chromium)")
@pytest.mark.parametrize(("path", "ready"), PAGES)
def test_page_renders_offline_in_chromium(site_server, chromium, tmp_path, path, ready):
    shot = tmp_path / "page.png"
    report = chromium.load(
        site_server.url + path,
        ready=ready,
        expr=f"[{PLOTS}, {MATH}]",
        timeout=60,
        settle=1.5 if path == "replays/" else 0.5,
        screenshot=shot,
    )
    assert not report.problems(), f"{path}: {report.problems()} (screenshot {shot})"
    if path == "replays/":
        fetched = {u: s for u, s in report.responses.items() if u.endswith(".viser")}
        assert fetched and set(fetched.values()) == {200}, f"recording not fetched: {fetched}"


def test_readme_example_runs_at_a_tiny_budget():
    """The README's Python example runs as written, its budgets cut (epochs, Q iterations, episodes)."""
    readme = (REPO / "README.md").read_text()
    (code,) = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "import haptic_click as hc" in b]
    small = code.replace("epochs=100", "epochs=1").replace("n_episodes=200", "n_episodes=3")
    small = small.replace("hc.QConfig(", "hc.QConfig(iterations=2, ").replace(
        "hc.train_elbo(model, train, val, elbo)", "hc.train_elbo(model, train, val, elbo, progress=False)"
    )
    assert small.count("epochs=1,") == 1 and "iterations=2" in small and "n_episodes=3" in small, small
    out = subprocess.run([sys.executable, "-c", small], capture_output=True, text=True, timeout=600, cwd=REPO)
    assert out.returncode == 0, out.stderr[-2000:]
    rate = float(out.stdout.strip().splitlines()[-1])
    assert 0.0 <= rate <= 1.0
