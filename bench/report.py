"""What every benchmark script writes: the machine beside the figures, one atomic JSON file."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from haptic_click.store.fileio import atomic_write_text


def machine(**versions: str) -> dict[str, Any]:
    """CPU count, Python and platform, plus the given library versions (name -> version)."""
    return {"cpu_count": os.cpu_count(), **versions, "python": sys.version.split()[0], "platform": platform.platform()}


def write_report(path: str | os.PathLike, report: dict[str, Any]) -> dict[str, Any]:
    """Write `report` as indented JSON to `path` atomically and say so; returns the report."""
    out = Path(path)
    atomic_write_text(out, json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")
    return report


def run_timed(main: Callable[[], Any]) -> None:
    """Run a script's `main` and print its total wall time."""
    t0 = time.perf_counter()
    main()
    print(f"total {time.perf_counter() - t0:.1f} s")
