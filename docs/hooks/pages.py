"""MkDocs hook: the pages drawn from the project itself at build time.

Markers in the Markdown pages are replaced by generated content:

* ``<!-- hc:figure episodes -->`` a static plotly figure of two recorded
  episodes of the standard dataset (taxels and knob angle around the click),
  drawn with the site's own ``plotly.min.js``;
* ``<!-- hc:benchmarks -->`` one table per ``bench/results/*.json`` (written by
  ``bench/*.py``), with the benchmark script's first docstring line;
* ``<!-- hc:paper -->`` the paper's reported numbers, from
  ``haptic_click.reproduce.PAPER`` (the ones the Results page compares against);
* ``<!-- hc:include PATH -->`` the Markdown file ``PATH`` of the repository
  (e.g. a dataset's datasheet), which must exist;
* ``<!-- hc:replays -->`` the stock viser client (copied by the ``offline``
  hook) in an iframe, and a link per ``.viser`` recording: the ones in
  ``docs/replays/`` plus one success and one failure per knob recorded from the
  standard dataset with ``haptic_click.widgets.viewer.record`` at build time.
"""

from __future__ import annotations

import ast
import json
import math
import re
import tempfile
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files
from mkdocs.utils import get_relative_url

from haptic_click.sim import KNOB_NAMES

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "bench"
KNOBS = tuple(KNOB_NAMES)  # the one source: the simulator's knobs
REPLAYS = "replays"
PLOTLY_URI = "assets/javascripts/plotly.min.js"  # copied by the offline hook
VISER_CLIENT = "viser-client"  # copied by the offline hook
_tmp: tempfile.TemporaryDirectory | None = None
_titles: dict[str, str] = {}  # recording uri -> link text


# --- the home figure --------------------------------------------------------------------------------


def _examples(ds) -> tuple[int, int]:
    """A successful episode and a failed one that went past its click (else any failure)."""
    import numpy as np

    clicked = np.asarray(ds.truth["click_step"]) >= 0
    ok = int(np.flatnonzero(ds.success)[0])
    late = np.flatnonzero(~ds.success & clicked)
    return ok, int(late[0] if len(late) else np.flatnonzero(~ds.success)[0])


def episodes_figure():
    """Taxels and knob angle of one successful and one failed stirrer episode (knobs-v2)."""
    import numpy as np
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    import haptic_click as hc

    ds = hc.load_standard(knob="stirrer", progress=False)
    ok, failed = _examples(ds)
    reason = str(ds.truth["failure"][failed]).replace("_", " ")
    picks = [("success", ok), (f"failure: {reason}", failed)]
    fig = make_subplots(
        rows=2,
        cols=2,
        shared_xaxes="columns",
        vertical_spacing=0.08,
        horizontal_spacing=0.08,
        row_heights=[0.62, 0.38],
        subplot_titles=[name for name, _ in picks],
    )
    dt = float(ds.meta.get("control_dt", 0.05))
    for col, (_, i) in enumerate(picks, start=1):
        n = int(ds.lengths[i])
        t = np.arange(n) * dt
        fig.add_trace(
            go.Heatmap(
                z=ds.obs[i, :n].T,
                x=t,
                y=np.arange(44),
                zmin=-1,
                zmax=1,
                colorscale="RdBu_r",
                showscale=col == 2,
                colorbar=dict(title="o_t", len=0.6, y=0.7),
                hovertemplate="t=%{x:.2f} s<br>taxel %{y}<br>%{z:.2f}<extra></extra>",
            ),
            row=1,
            col=col,
        )
        fig.add_trace(
            go.Scatter(
                x=t,
                y=np.degrees(ds.truth["knob_angle"][i, :n]),
                name="knob",
                line=dict(color="#1f5eea"),
                showlegend=col == 1,
                legendgroup="knob",
            ),
            row=2,
            col=col,
        )
        fig.add_trace(
            go.Scatter(
                x=t,
                y=np.degrees(ds.truth["gripper_angle"][i, :n]),
                name="gripper",
                line=dict(color="#999", dash="dot"),
                showlegend=col == 1,
                legendgroup="gripper",
            ),
            row=2,
            col=col,
        )
        click = int(ds.truth["click_step"][i])
        if click >= 0:
            for row in (1, 2):
                fig.add_vline(x=click * dt, line=dict(color="#e12323", width=1.5), row=row, col=col)
        fig.update_xaxes(title_text="time (s)", row=2, col=col)
    fig.update_yaxes(title_text="taxel (2 × 22)", row=1, col=1)
    fig.update_yaxes(title_text="angle (deg)", row=2, col=1)
    fig.update_layout(
        height=540, margin=dict(l=60, r=20, t=64, b=50), legend=dict(orientation="h", y=-0.16), template="plotly_white"
    )
    return fig


def _figure_html(page) -> str:
    src = get_relative_url(PLOTLY_URI, page.url)
    div = episodes_figure().to_html(
        include_plotlyjs=False, full_html=False, config={"displaylogo": False, "responsive": True}
    )
    return f'<script src="{src}"></script>\n<div class="hc-figure">{div}</div>'


# --- the paper's numbers ----------------------------------------------------------------------------


def paper_markdown() -> str:
    """The paper's Table I (right) and Table II as recorded in ``haptic_click.reproduce.PAPER``."""
    try:
        from haptic_click.reproduce import KNOBS as knobs, PAPER
    except ImportError:
        return "The paper's numbers are listed beside ours on the [Results](results/index.md) page."
    names = {
        "chance": "chance controller",
        "ours": "its model (with exploration)",
        "ours_no_explore": "its model without exploration",
        "lstm": "LSTM representation",
        "non_recurrent": "non-recurrent network",
    }
    rows = [
        [names.get(row, f"`{row}`")] + [f"{v:g} %" if v is not None else "–" for v in values]
        for row, values in PAPER["success"].items()
        if any(v is not None for v in values)
    ]
    timing = [
        ["its model: stop − click (s)"] + [f"{m:+.2f} ± {sd:.2f}" for m, sd in (PAPER["timing"][k] for k in knobs)]
    ]
    return (
        "| the paper's closed-loop success (Table I, right) | "
        + " | ".join(knobs)
        + " |\n"
        + "|---|"
        + "---|" * len(knobs)
        + "\n"
        + "\n".join("| " + " | ".join(r) + " |" for r in rows + timing)
    )


# --- benchmarks -------------------------------------------------------------------------------------


def _fmt(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.4g}" if abs(v) < 1e6 else f"{v:.3e}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v)
    return str(v).replace("|", "\\|")


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _script_summary(name: str) -> str:
    script = BENCH / f"bench_{name}.py"
    if not script.is_file():
        return ""
    doc = ast.get_docstring(ast.parse(script.read_text()))
    first = doc.strip().split("\n\n")[0].replace("\n", " ") if doc else ""
    return re.sub(r"^Benchmark:\s*", "", first)


def benchmark_section(path: Path) -> str:
    """One JSON result as Markdown: scalars in one table, each dict of dicts as its own."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise PluginError(f"{path}: not valid JSON ({exc})") from None
    name = path.stem
    out = [f"## {name}", ""]
    summary = _script_summary(name)
    if summary:
        out += [summary, ""]
    script = data.get("script", f"bench/bench_{name}.py")
    out += [f"From `bench/results/{path.name}`, written by `python {script}`.", ""]
    scalars = [
        [f"`{k}`", f"{len(v)} entries (in the file)" if isinstance(v, list) else v]
        for k, v in data.items()
        if not isinstance(v, dict) and k != "script"
    ]
    if scalars:
        out += [_table(["figure", "value"], scalars), ""]
    for key, value in data.items():
        if not isinstance(value, dict):
            continue
        out += [f"**{key}**", ""]
        if value and all(isinstance(v, dict) for v in value.values()):
            cols = list(dict.fromkeys(c for v in value.values() for c in v))
            rows = [[f"`{k}`"] + [v.get(c, "") for c in cols] for k, v in value.items()]
            out += [_table([key] + [f"`{c}`" for c in cols], rows), ""]
        else:
            out += [
                _table(
                    ["figure", "value"],
                    [[f"`{k}`", json.dumps(v) if isinstance(v, dict) else v] for k, v in value.items()],
                ),
                "",
            ]
    return "\n".join(out)


def benchmarks_markdown() -> str:
    results = sorted((BENCH / "results").glob("*.json"))
    if not results:
        return (
            '!!! note "No benchmark results yet"\n    Run `python bench/bench_*.py`; each '
            "writes `bench/results/<name>.json`, shown here."
        )
    return "\n\n".join(benchmark_section(p) for p in results)


# --- replays ----------------------------------------------------------------------------------------


def _record_defaults(out: Path) -> list[Path]:
    """One success and one failure (past the click if any) per knob of knobs-v2, as .viser."""
    import haptic_click as hc
    from haptic_click.widgets.viewer import episode_from_dataset, record

    paths = []
    for knob in KNOBS:
        ds = hc.load_standard(knob=knob, progress=False)
        for outcome, i in zip(("success", "failure"), _examples(ds)):
            path = record(episode_from_dataset(ds, i), out / f"{knob}_{outcome}.viser", overwrite=True)
            reason = str(ds.truth["failure"][i]) if "failure" in ds.truth else ""
            _titles[f"{REPLAYS}/{path.name}"] = f"{knob}: {outcome}" + (
                f" ({reason.replace('_', ' ')})" if outcome == "failure" and reason else ""
            )
            paths.append(path)
    return paths


def on_files(files: Files, config) -> Files:
    global _tmp
    committed = {f.src_uri for f in files if f.src_uri.startswith(f"{REPLAYS}/") and f.src_uri.endswith(".viser")}
    _tmp = tempfile.TemporaryDirectory(prefix="hc_replays_")
    for path in _record_defaults(Path(_tmp.name)):
        uri = f"{REPLAYS}/{path.name}"
        if uri not in committed:  # a committed recording of the same name wins
            files.append(File.generated(config, uri, abs_src_path=str(path)))
    return files


def _replay_order(uri: str) -> tuple:
    """The recorded defaults first (knob order, success first), then the others by name."""
    knob, _, outcome = Path(uri).stem.partition("_")
    if knob in KNOBS and outcome in ("success", "failure"):
        return (0, KNOBS.index(knob), outcome != "success", "")
    return (1, 0, False, uri)


def _replay_title(uri: str) -> str:
    return _titles.get(uri, Path(uri).stem.replace("_", " "))


def replays_html(page, files: Files) -> str:
    recordings = sorted(
        (f.src_uri for f in files if f.src_uri.startswith(f"{REPLAYS}/") and f.src_uri.endswith(".viser")),
        key=_replay_order,
    )
    if not recordings:
        raise PluginError("no .viser recording to show on the replays page")
    client = get_relative_url(f"{VISER_CLIENT}/", page.url)

    def src(uri: str) -> str:
        # playbackPath is fetched by the client, relative to viser-client/index.html; the
        # recording carries the viewer's camera
        return f"{client}?playbackPath=../{uri}"

    links = "\n".join(f'<li><a href="{src(u)}" target="hc-replay">{_replay_title(u)}</a></li>' for u in recordings)
    return (
        f'<iframe class="hc-replay" name="hc-replay" title="3D replay" '
        f'src="{src(recordings[0])}"></iframe>\n'
        f'<ul class="hc-replay-list">\n{links}\n</ul>'
    )


# --- markers ----------------------------------------------------------------------------------------

_INCLUDE = re.compile(r"<!-- hc:include (\S+) -->")


def _include(match: re.Match) -> str:
    path = (REPO / match.group(1)).resolve()
    if REPO not in path.parents or not path.is_file():
        raise PluginError(f"hc:include: {match.group(1)} is not a file of the repository")
    return path.read_text()


def on_page_markdown(markdown: str, page, config, files) -> str:
    markdown = _INCLUDE.sub(_include, markdown)
    if "<!-- hc:figure episodes -->" in markdown:
        markdown = markdown.replace("<!-- hc:figure episodes -->", _figure_html(page))
    if "<!-- hc:paper -->" in markdown:
        markdown = markdown.replace("<!-- hc:paper -->", paper_markdown())
    if "<!-- hc:benchmarks -->" in markdown:
        markdown = markdown.replace("<!-- hc:benchmarks -->", benchmarks_markdown())
    if "<!-- hc:replays -->" in markdown:
        markdown = markdown.replace("<!-- hc:replays -->", replays_html(page, files))
    return markdown


def on_serve(server, config, builder):
    server.watch(str(BENCH / "results"))
    return server


def on_post_build(config) -> None:
    global _tmp
    if _tmp is not None:
        _tmp.cleanup()
        _tmp = None
