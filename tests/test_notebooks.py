"""Every notebook runs top to bottom on a fresh kernel, in smoke mode (CI=1).

The jupytext percent scripts in ``notebooks/`` are the source: each is
converted here and executed with nbclient. Later notebooks (``0*.py``) are
picked up by the glob without editing this file. The paired ``.ipynb`` files
must be in sync with their scripts and carry no outputs. The notebooks with
apps run in JupyterLab in ``test_apps_live.py`` when Chromium is installed
(the same checks, and the apps driven): they are not run a second time here.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from browser import chromium_path
from test_apps_live import LIVE_NOTEBOOKS

jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
SCRIPTS = sorted(NOTEBOOKS.glob("0*.py"))


def test_notebooks_exist():
    assert [p.name for p in SCRIPTS][:3] == ["01_simulator_and_data.py", "02_elbo_training.py", "03_latent_space.py"]


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_notebook_says_what_it_needs_and_has_smoke_budgets(script):
    nb = jupytext.read(script)
    first = nb.cells[0]
    assert first.cell_type == "markdown" and "What it needs" in first.source, (
        "a notebook opens with what it teaches and what it needs"
    )
    assert any('SMOKE = "CI" in os.environ' in c.source for c in nb.cells if c.cell_type == "code")


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_notebook_runs_in_smoke_mode(script, monkeypatch):
    if script.stem in LIVE_NOTEBOOKS and chromium_path() is not None:
        pytest.skip("runs in JupyterLab in tests/test_apps_live.py, with the same checks")
    nb = jupytext.read(script)
    monkeypatch.setenv("CI", "1")  # the kernel inherits the environment: smoke budgets
    monkeypatch.setenv("PYDEVD_DISABLE_FILE_VALIDATION", "1")
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}}
    )
    start = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - start
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"
    ]
    assert not errors
    shown = sum(
        1
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if "text/html" in o.get("data", {}) and "Plotly.newPlot" in o["data"]["text/html"]
    )
    assert shown > 0, "figures are shown with fig.show() through the offline renderer"
    # timing is reported, never asserted; the smoke budgets aim at < 60 s each
    print(f"{script.name}: {elapsed:.1f} s in smoke mode, {shown} figures")


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_paired_ipynb_is_in_sync_and_has_no_outputs(script):
    paired = script.with_suffix(".ipynb")
    assert paired.exists(), f"run `jupytext --update --to ipynb {script.name}` in notebooks/"
    ipynb = jupytext.read(paired)
    source = jupytext.read(script)
    assert [c.source for c in ipynb.cells] == [c.source for c in source.cells], (
        f"{paired.name} is out of date: run `jupytext --update --to ipynb {script.name}` (--update keeps the cell ids)"
    )
    assert all(not c.get("outputs") for c in ipynb.cells if c.cell_type == "code")
