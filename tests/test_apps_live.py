"""The apps as a student meets them: each notebook with an app run in JupyterLab in headless Chromium.

A JupyterLab server is started on 127.0.0.1 (a free port, a random token, no
browser) in a temporary copy of the notebooks, with ``CI=1`` so the notebooks
run at their smoke budget, and stopped by its PID. Each notebook is opened and
run (every cell, no error output), then each app is driven with real mouse
and keyboard events through the DevTools protocol: sliders dragged, buttons
clicked, a path hovered and clicked, a number typed. Every action must change
the app's figures in the page (their SVG) and its text, and every figure must
be as wide as its place in the output. Set ``HC_LIVE_SHOTS`` to a folder to
keep a screenshot of each app.

These runs replace the plain nbclient runs of the same notebooks in
``test_notebooks.py`` (same checks: no error output, figures shown), so the
suite runs each of them once. Skipped only when Chromium is missing (CI
installs it); ``test_notebooks.py`` then runs them instead.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from browser import Chromium, JupyterLab, chromium_path

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
LIVE_NOTEBOOKS = ("01_simulator_and_data", "03_latent_space", "05_closed_loop")
"""The notebooks with apps: run here, so `test_notebooks` does not run them a second time."""
RUN_TIMEOUT = 420  # s for a whole notebook at its smoke budget (they take well under a minute alone)
ACT_TIMEOUT = 30  # s for the page to show the effect of one action

pytestmark = [
    pytest.mark.slow,
    pytest.mark.browser,
    pytest.mark.skipif(
        chromium_path() is None, reason="chromium is not installed (apt-get install chromium); CI installs it"
    ),
]

HELPERS = r"""
window.hc = {
  panel() {  // the notebook under test (a workspace may have restored others)
    for (const w of window.jupyterapp.shell.widgets('main'))
      if (w.content && w.sessionContext && w.context && w.context.path === window.hcPath) return w;
    return null;
  },
  ready() {
    const p = this.panel();
    return !!(p && p.content && p.sessionContext && p.sessionContext.session
              && p.sessionContext.session.kernel && p.sessionContext.session.kernel.status === 'idle');
  },
  codeCells() {
    const cells = this.panel().content.model.cells, out = [];
    for (let i = 0; i < cells.length; i++) if (cells.get(i).type === 'code') out.push(cells.get(i));
    return out;
  },
  errors() {
    const out = [];
    for (const c of this.codeCells())
      for (const o of c.outputs.toJSON()) if (o.output_type === 'error') out.push(o.ename + ': ' + o.evalue);
    return out;
  },
  progress() {
    const cells = this.codeCells(), p = this.panel();
    return cells.filter(c => c.executionCount !== null).length + ' of ' + cells.length + ' code cells run, kernel '
      + p.sessionContext.session.kernel.status;
  },
  shown() {  // figures shown through the offline notebook renderer (plotly.js embedded once)
    let n = 0;
    for (const c of this.codeCells())
      for (const o of c.outputs.toJSON())
        if (o.data && String(o.data['text/html'] || '').includes('Plotly.newPlot')) n++;
    return n;
  },
  finished() {
    if (!this.ready()) return false;
    return this.errors().length > 0 || this.codeCells().every(c => c.executionCount !== null);
  },
  cell(source) {
    for (const w of this.panel().content.widgets)
      if (w.model.type === 'code' && w.model.sharedModel.getSource().includes(source)) return w.node;
    throw new Error('no cell with ' + source);
  },
  app(source) { return this.cell(source).querySelector('.jp-OutputArea'); },
  box(el) {
    el.scrollIntoView({block: 'center', inline: 'nearest'});
    const r = el.getBoundingClientRect();
    return [r.left + r.width / 2, r.top + r.height / 2, r.width, r.height];
  },
  plots(source) { return [...this.app(source).querySelectorAll('.js-plotly-plot')]; },
  sig(source, k) {
    let text = '';
    for (const svg of this.plots(source)[k].querySelectorAll('svg.main-svg')) {
      const copy = svg.cloneNode(true);
      copy.querySelectorAll('.hoverlayer').forEach(e => e.remove());
      text += copy.outerHTML;
    }
    let h = 5381;
    for (let i = 0; i < text.length; i++) h = ((h * 33) ^ text.charCodeAt(i)) >>> 0;
    return h + ':' + text.length;
  },
  widths(source) {
    return this.plots(source).map(p => {
      const svg = p.querySelector('svg.main-svg');
      return [svg ? +svg.getAttribute('width') : 0, p.parentElement.getBoundingClientRect().width];
    });
  },
  text(source, selector) {
    // innerText for HTML (what is shown), textContent for SVG text (plotly's titles)
    return [...this.app(source).querySelectorAll(selector)]
      .map(e => (e.innerText !== undefined ? e.innerText : e.textContent)).join(' | ');
  },
  labelled(source, kind, label) {
    for (const w of this.app(source).querySelectorAll(kind))
      if ((w.querySelector('.widget-label') || {}).innerText === label) return w;
    throw new Error('no ' + kind + ' labelled ' + label);
  },
  handle(source, label) {
    return this.box(this.labelled(source, '.widget-hslider', label).querySelector('.noUi-handle'));
  },
  button(source, text) {
    for (const b of this.app(source).querySelectorAll('button')) if (b.innerText.trim() === text) return this.box(b);
    throw new Error('no button ' + text);
  },
  point(source, k, name, j) {
    const p = this.plots(source)[k];
    p.scrollIntoView({block: 'center'});
    const i = p.data.findIndex(t => t.name === name);
    const tr = p._fullData[i], xa = p._fullLayout.xaxis, ya = p._fullLayout.yaxis;
    if (j < 0) j = Math.floor(tr.x.length / 2);  // the middle of a path: its start is where all start
    const r = p.getBoundingClientRect();
    return [r.left + xa._offset + xa.l2p(tr.x[j]), r.top + ya._offset + ya.l2p(tr.y[j])];
  },
};
true
"""


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    root = tmp_path_factory.mktemp("live") / "notebooks"
    root.mkdir()
    for nb in NOTEBOOKS.glob("0*.ipynb"):
        shutil.copy(nb, root / nb.name)
    env = {
        "CI": "1",
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",
        "OMP_NUM_THREADS": "1",
        "HC_REPRODUCE_RUN": str(root / "no-reproduce-run"),
    }
    settings = {
        "@jupyterlab/notebook-extension:tracker": {"windowingMode": "none"},
        "@jupyterlab/apputils-extension:notification": {"fetchNews": "false", "checkForUpdates": False},
    }
    with JupyterLab(root, env=env, settings=settings) as server:
        yield server


def run_notebook(lab: JupyterLab, browser: Chromium, name: str) -> None:
    """Open ``name`` in JupyterLab, run every cell, and check that none failed."""
    report = browser.load(lab.url(name, workspace=Path(name).stem), ready="!!window.jupyterapp", timeout=60, settle=0.5)
    assert report.ready, report.problems()
    browser.evaluate(HELPERS + f"; window.hcPath = {js(name)}; true")
    assert browser.wait_for("hc.ready()", 90), "the kernel never became idle"
    browser.evaluate(
        "window.jupyterapp.shell.activateById(hc.panel().id),"
        " window.jupyterapp.commands.execute('notebook:run-all-cells'), true"
    )
    browser.pump(1.0)
    assert browser.wait_for("hc.finished()", RUN_TIMEOUT), (
        f"{name} did not finish in {RUN_TIMEOUT} s: {browser.evaluate('hc.progress()')}"
    )
    errors = browser.evaluate("hc.errors()")
    assert not errors, f"{name}: {errors}"
    assert browser.evaluate("hc.shown()") > 0, "figures are shown with fig.show() through the offline renderer"


def js(value: str) -> str:
    return repr(value)


def sigs(browser: Chromium, cell: str) -> list[str]:
    n = browser.evaluate(f"hc.plots({js(cell)}).length")
    return [browser.evaluate(f"hc.sig({js(cell)}, {k})") for k in range(n)]


def changed(
    browser: Chromium,
    cell: str,
    before: list[str],
    which: list[int],
    text_before: str,
    selector: str = ".widget-html-content",
) -> str:
    """Wait until the plots ``which`` and the app's text differ from ``before``; the new text."""
    ok = browser.wait_for(
        f"(() => {{ const b = {before!r}; return {which!r}.every(k => hc.sig({js(cell)}, k) !== b[k])"
        f" && hc.text({js(cell)}, {js(selector)}) !== {js(text_before)}; }})()",
        ACT_TIMEOUT,
    )
    after = sigs(browser, cell)
    assert ok, f"nothing changed in the page: plots {[k for k in which if after[k] == before[k]]} unchanged"
    return browser.evaluate(f"hc.text({js(cell)}, {js(selector)})")


def check_widths(browser: Chromium, cell: str) -> None:
    """Every figure of the app is as wide as its place (it resizes once the kernel answers its first frame).

    A figure whose widget model failed to initialise (anywidget gives it 2 s) never gets the kernel's
    answers: it stays at plotly's default 700 px and stops updating, so any such error fails here too.
    """
    fits = f"hc.widths({js(cell)}).every(([w, room]) => Math.abs(w - room) <= 0.05 * room)"
    fitted = browser.wait_for(f"hc.widths({js(cell)}).length > 0 && {fits}", ACT_TIMEOUT)
    failed = [e for e in browser.errors() if "[anywidget]" in e or "[haptic_click]" in e]
    assert not failed, f"widget models failed in the page: {failed}"
    assert fitted, f"figures not as wide as their place in the output: {browser.evaluate(f'hc.widths({js(cell)})')}"
    # what each view's width observer refits with: plotly sets it for a responsive figure
    handlers = "[...document.querySelectorAll('.js-plotly-plot')].map((g) => typeof g._responsiveChartHandler)"
    assert set(browser.evaluate(handlers)) == {"function"}


def drag_slider(browser: Chromium, cell: str, label: str, dx: float) -> None:
    x, y, _, _ = browser.evaluate(f"hc.handle({js(cell)}, {js(label)})")
    browser.drag(x, y, x + dx, y)


def click_button(browser: Chromium, cell: str, text: str) -> None:
    x, y, _, _ = browser.evaluate(f"hc.button({js(cell)}, {js(text)})")
    browser.click(x, y)


def shoot(browser: Chromium, cell: str, name: str) -> None:
    folder = os.environ.get("HC_LIVE_SHOTS")
    if folder:
        browser.evaluate(f"hc.app({js(cell)}).scrollIntoView({{block: 'start'}}), true")
        browser.pump(0.5)
        browser.screenshot(Path(folder) / f"{name}.png")


def text_of(browser: Chromium, cell: str, selector: str = ".widget-html-content") -> str:
    return browser.evaluate(f"hc.text({js(cell)}, {js(selector)})")


def test_notebook_01_scrubber_and_knob_lab(lab):
    with Chromium(size=(1400, 1000), timeout=60) as browser:
        run_notebook(lab, browser, "01_simulator_and_data.ipynb")
        cell = "scrubber = TactileScrubber"
        check_widths(browser, cell)
        shoot(browser, cell, "01_scrubber")
        before, info = sigs(browser, cell), text_of(browser, cell)
        drag_slider(browser, cell, "step t", 150)  # fingertips recoloured, cursor moved
        info = changed(browser, cell, before, [0, 1], info)
        assert re.search(r"t = \d+\.\d\d s", info) and "t = 0.00 s" not in info
        before = sigs(browser, cell)
        click_button(browser, cell, "")  # Play is the first button of the Play widget (an icon)
        info = changed(browser, cell, before, [0, 1], info)
        cell = "lab = KnobLab"
        check_widths(browser, cell)
        before, info = sigs(browser, cell), text_of(browser, cell)
        drag_slider(browser, cell, "grasp force (N)", 120)  # the episode re-simulated with a firmer grasp
        changed(browser, cell, before, [1], info)
        shoot(browser, cell, "01_knob_lab")


def test_notebook_03_latent_explorer(lab):
    cell = "explorer = LatentExplorer"
    with Chromium(size=(1400, 1000), timeout=60) as browser:
        run_notebook(lab, browser, "03_latent_space.ipynb")
        check_widths(browser, cell)
        plots = browser.evaluate(f"hc.plots({js(cell)}).length")
        assert plots == 5  # map, recorded frame, predicted frame, probe, signals
        before, info = sigs(browser, cell), text_of(browser, cell)
        drag_slider(browser, cell, "step t", 100)  # the marker, both frames, the probe and the signals
        info = changed(browser, cell, before, [0, 1, 2, 3, 4], info)
        # hover a point of another path: the preview and the hover line; then click it: selected there
        for target, j in (("reward -1", 0), ("episode 1", -1), ("episode 3", -1)):
            x, y = browser.evaluate(f"hc.point({js(cell)}, 0, {js(target)}, {j})")
            before, shown = sigs(browser, cell), text_of(browser, cell)
            browser.mouse("move", x - 30, y - 30)
            browser.mouse("move", x, y)
            hovered = browser.wait_for(
                f"(() => {{ const s = hc.text({js(cell)}, '.widget-html-content'); if (s === {js(shown)}) return null;"
                f" const m = /hover: episode (\\d+) \\(.*?\\) · step (\\d+)/.exec(s); return m && [m[1], m[2]]; }})()",
                ACT_TIMEOUT,
            )
            assert hovered, f"hovering {target} previewed nothing"
            browser.pump(0.5)  # the last hover event wins: read the hover line again
            episode, step = browser.evaluate(
                f"/hover: episode (\\d+) \\(.*?\\) · step (\\d+)/.exec(hc.text({js(cell)}, "
                f"'.widget-html-content')).slice(1)"
            )
            browser.click(x, y)
            selected = browser.wait_for(
                f"hc.text({js(cell)}, '.widget-html-content').includes('episode {episode} (')"
                f" && hc.text({js(cell)}, '.widget-html-content').includes('step {step} (')",
                ACT_TIMEOUT,
            )
            assert selected, f"clicking {target} did not select episode {episode} at step {step}"
        assert sigs(browser, cell)[0] != before[0]
        shoot(browser, cell, "03_latent_explorer")
        before = sigs(browser, cell)
        click_button(browser, cell, "PCA")
        assert browser.wait_for(
            f"hc.plots({js(cell)})[0].querySelector('.xtitle').textContent === 'PC 1'", ACT_TIMEOUT
        ), "the PCA projection was not drawn"
        assert sigs(browser, cell)[0] != before[0]


def test_notebook_05_policy_stepper(lab):
    cell = "stepper = PolicyStepper"
    with Chromium(size=(1400, 1000), timeout=60) as browser:
        run_notebook(lab, browser, "05_closed_loop.ipynb")
        check_widths(browser, cell)
        shoot(browser, cell, "05_policy_stepper")
        before, info = sigs(browser, cell), text_of(browser, cell)
        click_button(browser, cell, "step ▶")
        info = changed(browser, cell, before, [0], info)
        assert info.startswith("step 1 ")
        before = sigs(browser, cell)
        drag_slider(browser, cell, "step t", 200)
        info = changed(browser, cell, before, [0], info)
        assert not info.startswith("step 1 ")
        seed = f"hc.labelled({js(cell)}, '.widget-text', 'seed').querySelector('input')"
        x, y, _, _ = browser.evaluate(f"hc.box({seed})")
        browser.click(x, y)  # focus the seed box, select its text, type a new seed, Enter
        assert browser.wait_for(f"document.activeElement === {seed}", ACT_TIMEOUT), "the seed box took no focus"
        browser.evaluate(f"{seed}.select(), true")
        browser.type_text("7")
        browser.press_key("Enter", "Enter", 13)
        assert browser.evaluate(f"{seed}.value") == "7"
        before = sigs(browser, cell)
        click_button(browser, cell, "run episode")
        assert browser.wait_for(f"hc.text({js(cell)}, '.gtitle').includes('seed 7')", ACT_TIMEOUT), (
            f"run episode did not re-run with the typed seed: {text_of(browser, cell, '.gtitle')!r}"
        )
        changed(browser, cell, before, [0], info)
