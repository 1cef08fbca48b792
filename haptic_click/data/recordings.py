"""Your own tactile recordings from CSV files, as a `HapticDataset` (standard library ``csv`` + numpy).

Layouts (``path``):

* one CSV file: one recording;
* a folder of CSV files: each file is one recording;
* a folder of folders: each sub-folder is one recording, and its CSV files (e.g. ``tactile.csv``
  and ``robot.csv``) are joined by row.

**Alignment rule** for the files of one recording: without a time column, row ``i`` of every file
is the same instant and all are cut to the shortest (a difference of more than ``max_trim`` rows
is an error: files logged at different rates need a time column). With ``time="t"`` every file
has that column; the recording's clock is the timestamps of its first file in name order (or, with ``rate``, a
regular grid at ``rate`` Hz), from the latest start to the earliest end, and every file gives,
at each instant, its last row at or before it (a causal zero-order hold).

Columns are chosen by comma-separated names or glob patterns (``"txl*,txr*"``), in the order of
the patterns and then of the header. ``dedupe=True`` drops rows whose observations repeat the
previous row's (a sensor updating at 10 Hz in a 40 Hz log). Every error is one line naming the
file and the field (and the column and row where there is one).
"""

from __future__ import annotations

import csv
import fnmatch
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .dataset import DatasetError, HapticDataset

Table = tuple[list[str], np.ndarray]
"""A CSV file: its header and its cells as text ``[rows, columns]``."""


def _err(src: Any, field: str, msg: str) -> DatasetError:
    return DatasetError(f"{src}: field '{field}': {msg}")


def patterns(spec: str | Sequence[str] | None) -> list[str]:
    """``"a,b*"`` or ``["a", "b*"]`` -> ``["a", "b*"]`` (blanks dropped)."""
    if spec is None:
        return []
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    return [p.strip() for p in items if p.strip()]


def select(header: Sequence[str], spec: str | Sequence[str], src: Any, field: str) -> list[str]:
    """The columns of ``header`` matching ``spec``, each once, in pattern order then header order.

    Raises:
        DatasetError: a pattern that matches no column.
    """
    out: list[str] = []
    for pat in patterns(spec):
        hits = [c for c in header if fnmatch.fnmatchcase(c, pat)]
        if not hits:
            shown = ", ".join(header[:8]) + (", ..." if len(header) > 8 else "")
            raise _err(src, field, f"no column matches {pat!r} (columns: {shown})")
        out += [c for c in hits if c not in out]
    return out


def read_csv(path: str | os.PathLike) -> Table:
    """Read a CSV file with a header row into text cells.

    Raises:
        DatasetError: an empty file, a duplicated column name or a row of another width.
    """
    path = Path(path)
    with open(path, newline="", encoding="utf-8-sig") as f:
        rows = [r for r in csv.reader(f) if r]
    if not rows:
        raise _err(path, "header", "empty file (expected a header row of column names)")
    header = [h.strip() for h in rows[0]]
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise _err(path, "header", f"column {dup[0]!r} appears twice")
    for i, r in enumerate(rows[1:], 2):
        if len(r) != len(header):
            raise _err(path, "rows", f"line {i} has {len(r)} cells, the header {len(header)}")
    if len(rows) < 2:
        raise _err(path, "rows", "no data rows")
    return header, np.array(rows[1:], dtype=str).reshape(len(rows) - 1, len(header))


def numbers(table: Table, cols: Sequence[str], src: Any, field: str) -> np.ndarray:
    """Columns ``cols`` as float64 ``[rows, len(cols)]``; a cell that is not a number is an error."""
    header, cells = table
    out = np.empty((len(cells), len(cols)))
    for j, c in enumerate(cols):
        col = cells[:, header.index(c)]
        for i, v in enumerate(col):
            try:
                out[i, j] = float(v)
            except ValueError:
                raise _err(src, field, f"column {c!r}, data row {i + 1}: {str(v)!r} is not a number") from None
    return out


def recordings(path: str | os.PathLike) -> list[tuple[str, list[Path]]]:
    """``(name, csv files)`` of every recording under ``path`` (see the module for the layouts)."""
    path = Path(path)
    if path.is_file():
        return [(path.stem, [path])]
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such file or folder of recordings")
    dirs = sorted(p for p in path.iterdir() if p.is_dir() and any(p.glob("*.csv")))
    files = sorted(path.glob("*.csv"))
    if dirs and files:
        raise _err(path, "layout", "holds both CSV files and folders of CSV files: use one layout")
    if not dirs and not files:
        raise _err(path, "layout", "no CSV files and no folders of CSV files")
    return [(d.name, sorted(d.glob("*.csv"))) for d in dirs] if dirs else [(f.stem, [f]) for f in files]


def join(files: Sequence[Path], time: str | None = None, rate: float | None = None, max_trim: int = 2) -> Table:
    """Join the CSV files of one recording by row (the module's alignment rule).

    Returns:
        One table: the time column once (if any), then every other column of every file.
    """
    tables = [read_csv(f) for f in files]
    seen: dict[str, Path] = {}
    for f, (header, _) in zip(files, tables):
        for c in header:
            if c != time and c in seen:
                raise _err(f, "header", f"column {c!r} is also in {seen[c].name}: names must be unique")
            seen.setdefault(c, f)
    if time is None:
        if rate is not None:
            raise _err(files[0], "time", "resampling to a rate needs a time column (time=...)")
        n = [len(cells) for _, cells in tables]
        if max(n) - min(n) > max_trim:
            raise _err(
                files[n.index(min(n))],
                "rows",
                f"{min(n)} rows, but {files[n.index(max(n))].name} has "
                f"{max(n)}: more than max_trim={max_trim} apart (files of different rates need a time column)",
            )
        return [c for h, _ in tables for c in h], np.concatenate([cells[: min(n)] for _, cells in tables], 1)
    stamps = []
    for f, t in zip(files, tables):
        if time not in t[0]:
            raise _err(f, "time", f"no column {time!r}")
        s = numbers(t, [time], f, "time")[:, 0]
        if (np.diff(s) < 0).any():
            raise _err(f, "time", f"column {time!r} goes back in time at data row {int(np.argmax(np.diff(s) < 0)) + 2}")
        stamps.append(s)
    start, end = max(s[0] for s in stamps), min(s[-1] for s in stamps)
    if rate is not None:
        grid = start + np.arange(int(np.floor((end - start) * rate + 1e-9)) + 1) / rate
    else:
        grid = stamps[0][(stamps[0] >= start) & (stamps[0] <= end)]
    if len(grid) == 0:
        raise _err(files[0], "time", "the files do not overlap in time")
    header, parts = [time], [np.array([repr(float(g)) for g in grid])[:, None]]
    for s, (h, cells) in zip(stamps, tables):
        rows = np.searchsorted(s, grid + 1e-9, side="right") - 1  # last row at or before each instant
        keep = [j for j, c in enumerate(h) if c != time]
        header += [h[j] for j in keep]
        parts.append(cells[rows][:, keep])
    return header, np.concatenate(parts, 1)


def _per_recording(table: Table, col: str, src: Any, field: str) -> str:
    values = np.unique(table[1][:, table[0].index(col)])
    if len(values) != 1:
        raise _err(src, field, f"column {col!r} must hold one value per recording, found {sorted(values)[:3]}")
    return str(values[0]).strip()


def load_recordings(
    path: str | os.PathLike,
    obs: str | Sequence[str],
    actions: str | Sequence[str],
    rewards: str | None = None,
    success: str | None = None,
    fields: str | Sequence[str] = (),
    time: str | None = None,
    rate: float | None = None,
    dedupe: bool = False,
    max_trim: int = 2,
    discrete_actions: bool = False,
    n_actions: int | None = None,
    meta: dict[str, Any] | None = None,
) -> HapticDataset:
    """Import recordings from CSV files (``HapticDataset.from_csv``).

    Args:
        path: a CSV file, a folder of CSV files, or a folder of recording folders.
        obs: observation columns (names or globs), ``D`` of them.
        actions: action columns: continuous floats ``[T, A]`` (e.g. joint velocities), or
            with ``discrete_actions`` one column of integer phases.
        rewards: a column of per-step expert labels in {-1, 0, 1} (default all 0).
        success: a column holding one value per recording (``1/0``, ``true/false``, ``yes/no``).
        fields: per-recording columns kept as ``truth[name]`` ``[N]`` (e.g. a "dropped" flag).
        time: the time column (seconds) that joins the files (see the module's rule).
        rate: resample onto a regular grid at this many Hz (needs ``time``).
        dedupe: drop rows whose observations repeat the previous row's.
        max_trim: most rows the files of a recording may differ by without ``time``.
        discrete_actions: the action column holds phases ``0 .. n_actions - 1``.
        n_actions: number of phases (discrete only; default ``max + 1``, with a warning).
        meta: extra ``meta`` entries.

    Returns:
        The dataset; ``truth["recording"]`` names each recording (for ``split(by="recording")``).
    """
    if rate is not None and not rate > 0:
        raise _err(path, "rate", f"must be > 0 Hz, got {rate}")
    names, o_list, a_list, r_list, s_list = [], [], [], [], []
    extra: dict[str, list[str]] = {f: [] for f in patterns(fields)}
    cols: dict[str, list[str]] = {}
    for name, files in recordings(path):
        src = files[0].parent if len(files) > 1 else files[0]
        table = join(files, time, rate, max_trim)
        cols = {"obs": select(table[0], obs, src, "obs"), "actions": select(table[0], actions, src, "actions")}
        if discrete_actions and len(cols["actions"]) != 1:
            raise _err(src, "actions", f"discrete actions need one column of phases, got {cols['actions']}")
        o = numbers(table, cols["obs"], src, "obs")
        keep = np.ones(len(o), bool)
        if dedupe:
            keep[1:] = (o[1:] != o[:-1]).any(1)
        o_list.append(o[keep])
        a = numbers(table, cols["actions"], src, "actions")[keep]
        a_list.append(a[:, 0] if discrete_actions else a)
        if rewards is not None:
            r_list.append(numbers(table, select(table[0], rewards, src, "rewards")[:1], src, "rewards")[keep, 0])
        if success is not None:
            s_list.append(_per_recording(table, select(table[0], success, src, "success")[0], src, "success"))
        for f in extra:
            extra[f].append(_per_recording(table, select(table[0], f, src, f"truth/{f}")[0], src, f"truth/{f}"))
        names.append(name)
    truth: dict[str, Any] = {"recording": np.array(names)}
    for f, values in extra.items():
        try:
            truth[f] = np.array([float(v) for v in values])
        except ValueError:
            truth[f] = np.array(values)
    info = {
        "source": str(Path(path)),
        "columns": cols,
        "time": time,
        "rate_hz": rate,
        "dedupe": dedupe,
        "actions": "discrete" if discrete_actions else "continuous",
        **(meta or {}),
    }
    try:
        return HapticDataset.from_arrays(
            o_list,
            a_list,
            r_list or None,
            np.array(s_list) if s_list else None,
            truth,
            info,
            n_actions if discrete_actions else None,
        )
    except DatasetError as e:  # name the folder, not "<arrays>", and the recording of an episode
        msg = str(e).replace("<arrays>", str(path), 1)
        if "(episode " in msg:
            i = int(msg.split("(episode ", 1)[1].split(",")[0].split(")")[0])
            msg += f" [episode {i} = recording {names[i]!r}]"
        raise DatasetError(msg) from None
