"""Benchmark: building the docs site with every tutorial notebook at its full budget.

Runs ``mkdocs build --strict`` twice with ``CI`` unset (the notebooks' full budgets)
and a fresh notebook cache: a cold build that executes every notebook, then a
cached rebuild. Reports the wall time of both, each notebook's execution time (from
the build log), the site's size and the largest pages, and writes them to
``bench/results/docs.json`` (atomic). Asserts nothing; the machine may be shared, so
the load average at the start is recorded too.
Run: ``python bench/bench_docs.py``.
"""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from haptic_click.store.fileio import atomic_write_text

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "bench" / "results" / "docs.json"
_START = re.compile(r"Converting notebook \(execute=True\): (\S+)")
_DONE = re.compile(r"Cache miss, writing: (\S+)")


def timed_build(site: Path, cache: Path) -> dict:
    """One strict build; returns its wall time, per-notebook times and the log."""
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "HC_DOCS_NOTEBOOKS")}
    env.update(HC_DOCS_CACHE=str(cache), NO_MKDOCS_2_WARNING="1")
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(REPO / "mkdocs.yml"), "-d", str(site)]
    start = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[tuple[float, str]] = []

    def read() -> None:
        for line in proc.stdout:
            lines.append((time.monotonic() - start, line.rstrip()))

    reader = threading.Thread(target=read)
    reader.start()
    returncode = proc.wait()
    reader.join()
    wall = time.monotonic() - start
    began, notebooks = {}, {}
    for t, line in lines:
        if m := _START.search(line):
            began[m.group(1)] = t
        elif (m := _DONE.search(line)) and m.group(1) in began:
            notebooks[Path(m.group(1)).stem] = round(t - began[m.group(1)], 2)
    return {
        "returncode": returncode,
        "wall_s": wall,
        "notebooks": notebooks,
        "log": "\n".join(line for _, line in lines),
    }


def site_figures(site: Path) -> dict:
    pages = sorted(site.rglob("*.html"), key=lambda p: p.stat().st_size, reverse=True)
    size = sum(p.stat().st_size for p in site.rglob("*") if p.is_file())
    return {
        "site_mib": round(size / 2**20, 2),
        "html_pages": len(pages),
        "largest_pages_mib": {str(p.relative_to(site).parent): round(p.stat().st_size / 2**20, 2) for p in pages[:5]},
    }


def versions() -> dict:
    from importlib.metadata import version

    names = ("mkdocs", "mkdocs-material", "mkdocs-jupyter", "mkdocstrings-python", "plotly", "nbclient", "torch")
    out = {}
    for name in names:
        try:
            out[name] = version(name)
        except Exception:
            out[name] = None
    return out


def main() -> int:
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="hc_bench_docs_") as tmp:
        site, cache = Path(tmp) / "site", Path(tmp) / "cache"
        print("cold build (every notebook executed at full budget)...", flush=True)
        cold = timed_build(site, cache)
        if cold["returncode"] != 0:
            print(cold["log"][-4000:], file=sys.stderr)
            print(f"error: the docs build failed ({cold['returncode']}); nothing written", file=sys.stderr)
            return 1
        figures = site_figures(site)
        print("cached rebuild...", flush=True)
        cached = timed_build(site, cache)
    result = {
        "benchmark": "docs_build",
        "build_s_cold": round(cold["wall_s"], 2),
        "build_s_cached": round(cached["wall_s"], 2) if cached["returncode"] == 0 else None,
        "notebooks_s_total": round(sum(cold["notebooks"].values()), 2),
        **figures,
        "notebooks": {name: {"execute_s": s} for name, s in sorted(cold["notebooks"].items())},
        "load_average_at_start": round(load, 2),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": versions(),
    }
    for key in ("build_s_cold", "build_s_cached", "notebooks_s_total", "site_mib"):
        print(f"{key:>20}: {result[key]}")
    for name, s in result["notebooks"].items():
        print(f"{name:>28}: {s['execute_s']} s")
    atomic_write_text(OUT, json.dumps(result, indent=2) + "\n")
    print(f"wrote {OUT.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
