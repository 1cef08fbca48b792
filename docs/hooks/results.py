"""The results page: the tables that ``haptic-click reproduce`` writes.

As a MkDocs hook it replaces ``<!-- hc:results -->`` with
``docs/results/tables.md`` (the committed tables), or, when that file is absent,
with the newest ``runs/*/tables.md`` (saying which run it was), or with a note.

As a script it copies a run's tables into the docs, atomically::

    python docs/hooks/results.py            # the newest runs/*/tables.md
    python docs/hooks/results.py runs/full  # a given run folder (or its tables.md)
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TABLES = REPO / "docs" / "results" / "tables.md"
RUNS = REPO / "runs"
MARKER = "<!-- hc:results -->"


def latest_run_tables() -> Path | None:
    """The most recently written ``runs/*/tables.md``, if any."""
    found = [p for p in RUNS.glob("*/tables.md") if p.is_file()]
    return max(found, key=lambda p: p.stat().st_mtime) if found else None


def _demote(markdown: str) -> str:
    """Headings one level down, so the tables sit under the page's own title."""
    out, fence = [], False
    for line in markdown.splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fence = not fence
        if not fence and re.match(r"^#{1,5} ", line):
            line = "#" + line
        out.append(line)
    return "\n".join(out)


def results_markdown() -> str:
    if TABLES.is_file():
        return _demote(TABLES.read_text())
    run = latest_run_tables()
    if run is not None:
        rel = run.relative_to(REPO).as_posix()
        return (
            f'!!! info "Tables of the run `{rel}`"\n    `docs/results/tables.md` is not there, so '
            f"this page shows the newest run. `python docs/hooks/results.py` copies it into "
            f"the docs.\n\n" + _demote(run.read_text())
        )
    return (
        '!!! note "No results yet"\n    Run `haptic-click reproduce --out runs/NAME` (add '
        "`--quick` for a small budget), then `python docs/hooks/results.py` to copy "
        "`runs/NAME/tables.md` to `docs/results/tables.md`."
    )


def on_page_markdown(markdown: str, page, config, files) -> str:
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, results_markdown())
    return markdown


def on_serve(server, config, builder):
    server.watch(str(TABLES.parent))
    return server


def copy_tables(source: Path | None = None) -> Path:
    """Copy a run's ``tables.md`` to ``docs/results/tables.md`` (temp file + ``os.replace``)."""
    if source is None:
        source = latest_run_tables()
        if source is None:
            raise FileNotFoundError(f"no {RUNS.name}/*/tables.md: run `haptic-click reproduce` first")
    elif source.is_dir():
        source = source / "tables.md"
    text = source.read_text()
    TABLES.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=TABLES.parent, prefix=".tables.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, TABLES)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return TABLES


if __name__ == "__main__":
    try:
        written = copy_tables(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(1)
    print(f"wrote {written.relative_to(REPO)}")
