"""Training-run folders and their manifest, ``run.json``.

A run folder (``haptic-click train --out RUN``) holds ``model.pt``,
``history.json``, optionally ``q.pt`` (``haptic-click qlearn``) and
``normaliser.json`` (``train --normalise``: fitted on the training split, applied to every split
the run reads) and ``run.json``, the manifest, written **last** and atomically::

    {"format": "haptic_click.run", "schema_version": 1,
     "model": "ours", "class": "HapticPOMDP", "knob": "fan", "seed": 0, "val_fraction": 0.2,
     "data": {"path": "/abs/fan.npz", "sha256": "..."} | {"standard": "knobs-v2", "knob": "fan"},
     "val_data": {"path": ..., "sha256": ...} (train --val; then val_fraction is 0),
     "split_by": null | "recording", "normalise": null | "zscore" | "grasp",
     "elbo": {...}, "q": {...} (after qlearn), "versions": {...},
     "files": {"model": {"name": "model.pt", "sha256": "..."}, "history": {...}, "q": {...}}}

A writer first removes the old manifest, then writes the files, then the new
manifest, so a run interrupted at any moment is either complete or refused.
`read_manifest` refuses, in one line naming the file, a missing, damaged or
inconsistent run: a listed file that is missing or whose bytes changed, and a
``q.pt`` (or other run file) the manifest does not list (a stale or foreign
file, e.g. one left from an earlier run in the same folder).
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

from .fileio import atomic_write_text, sha256_file

RUN_FILE = "run.json"
RUN_FORMAT = "haptic_click.run"
RUN_SCHEMA = 1
FILES = {"model": "model.pt", "history": "history.json", "q": "q.pt", "normaliser": "normaliser.json"}
"""The files a run may hold, by role."""
REQUIRED = ("model", "class", "knob", "seed", "val_fraction", "data", "files")


class RunError(ValueError):
    """A run folder is missing, incomplete, damaged or inconsistent."""


def versions() -> dict[str, str]:
    """Versions of the package and of the libraries its results depend on."""
    import gymnasium
    import numpy as np
    import sklearn
    import torch

    from .. import __version__

    return {
        "haptic_click": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "scikit-learn": sklearn.__version__,
    }


def data_record(path: str | os.PathLike | None, knob: str | None, standard: str = "knobs-v2") -> dict[str, Any]:
    """How a run names its training data: a file (with its digest) or a standard set."""
    if path is None:
        return {"standard": standard, "knob": knob}
    path = Path(path).resolve()
    return {"path": str(path), "sha256": sha256_file(path)}


def invalidate(folder: str | os.PathLike) -> None:
    """Remove a run's manifest first, then its files: what is left is refused, never mixed."""
    folder = Path(folder)
    (folder / RUN_FILE).unlink(missing_ok=True)
    for name in FILES.values():
        (folder / name).unlink(missing_ok=True)


def write_manifest(folder: str | os.PathLike, fields: dict[str, Any], roles: tuple[str, ...]) -> dict[str, Any]:
    """Write ``run.json`` (last, atomically) with the digests of the files of `roles`.

    Args:
        folder: the run folder.
        fields: the run's description (`REQUIRED` keys except ``files``).
        roles: which of `FILES` the run holds now.

    Returns:
        The manifest written.
    """
    folder = Path(folder)
    missing = [k for k in REQUIRED if k != "files" and k not in fields]
    if missing:
        raise RunError(f"run manifest misses {missing}")
    files = {role: {"name": FILES[role], "sha256": sha256_file(folder / FILES[role])} for role in roles}
    manifest = {"format": RUN_FORMAT, "schema_version": RUN_SCHEMA, **fields, "files": files, "versions": versions()}
    atomic_write_text(folder / RUN_FILE, json.dumps(manifest, indent=2))
    return manifest


def read_manifest(
    folder: str | os.PathLike, need: tuple[str, ...] = ("model",), ignore: tuple[str, ...] = ()
) -> dict[str, Any]:
    """Read and verify a run's manifest against the files beside it.

    Args:
        folder: the run folder.
        need: roles that must be present (e.g. ``("model", "q")`` to run a policy).
        ignore: roles not checked (a writer about to replace them).

    Raises:
        RunError: one line naming the file: not a run, an incomplete or damaged
            manifest, a missing, changed, stale or foreign file.
    """
    folder = Path(folder)
    path = folder / RUN_FILE
    if not folder.is_dir():
        raise RunError(
            f"{folder} is not a training run (no such folder; `haptic-click train --out {folder}` makes one)"
        )
    if not path.is_file():
        if (folder / FILES["model"]).exists():
            raise RunError(
                f"{path} is missing beside {FILES['model']}: an incomplete run (interrupted?); train again with --force"
            )
        raise RunError(f"{folder} is not a training run (no {RUN_FILE}; `haptic-click train` makes one)")
    try:
        manifest = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != RUN_FORMAT:
        raise RunError(f'{path}: not a haptic_click run manifest (no "format": "{RUN_FORMAT}")')
    if manifest.get("schema_version") != RUN_SCHEMA:
        raise RunError(f"{path}: run schema {manifest.get('schema_version')!r}, this version reads {RUN_SCHEMA}")
    missing = [k for k in REQUIRED if k not in manifest]
    if missing:
        raise RunError(f"{path}: damaged manifest, missing {missing}")
    files = manifest["files"]
    if not isinstance(files, dict) or not all(
        isinstance(v, dict) and {"name", "sha256"} <= set(v) for v in files.values()
    ):
        raise RunError(f'{path}: damaged manifest, "files" must map roles to {{name, sha256}}')
    for role, name in FILES.items():
        if role in ignore:
            continue
        on_disk = (folder / name).exists()
        if role in files:
            if not on_disk:
                hint = f"; run `haptic-click qlearn --run {folder} --force`" if role == "q" else ""
                raise RunError(f"{folder / name} is missing (listed in {path}){hint}")
            if sha256_file(folder / name) != files[role]["sha256"]:
                raise RunError(f"{folder / name} does not match {path} (changed or replaced after the run was written)")
        elif on_disk:
            raise RunError(
                f"{folder / name} is not part of the run in {path} (stale or foreign, e.g. left by "
                f"an earlier run); remove it or redo that step with --force"
            )
    for role in need:
        if role not in files:
            raise RunError(
                f"{path}: the run has no {FILES[role]} yet"
                + (f" (run `haptic-click qlearn --run {folder}`)" if role == "q" else "")
            )
    return manifest


def load_data(manifest: dict[str, Any], run: str | os.PathLike, key: str = "data"):
    """The dataset a run was trained on (or its held-out ``val_data``), checked against its digest."""
    from ..data.dataset import HapticDataset
    from ..data.standard import load_standard

    rec = manifest[key]
    if not isinstance(rec, dict):
        raise RunError(f'{Path(run) / RUN_FILE}: damaged manifest, "{key}" must be a record')
    if "path" in rec:
        path = Path(rec["path"])
        if not path.is_file():
            raise RunError(f"{Path(run) / RUN_FILE}: its {key} {path} is gone")
        if sha256_file(path) != rec.get("sha256"):
            raise RunError(f"{path} changed since the run in {Path(run) / RUN_FILE} was trained on it")
        return HapticDataset.load(path)
    return load_standard(rec["standard"], rec["knob"])


def load_splits(manifest: dict[str, Any], run: str | os.PathLike):
    """A verified run's ``(train, val)`` as the model saw them: split (or ``val_data``), then normalised.

    Returns:
        ``(train, val)`` ``HapticDataset``s; ``val`` is None for a run trained without held-out data.
    """
    data = load_data(manifest, run)
    if manifest.get("val_data"):
        train, val = data, load_data(manifest, run, "val_data")
    elif manifest["val_fraction"]:
        train, val = data.split(manifest["val_fraction"], seed=manifest["seed"], by=manifest.get("split_by"))
    else:
        train, val = data, None
    if "normaliser" in manifest["files"]:
        from ..data.normalise import load_normaliser

        norm = load_normaliser(Path(run) / FILES["normaliser"])
        train, val = norm(train), (None if val is None else norm(val))
    return train, val
