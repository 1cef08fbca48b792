"""The standard dataset `knobs-v1`: where it lives, how it was made, how to load it.

`load_standard` reads `datasets/knobs-v1/<knob>.npz` from the repository when
it is there (checking the manifest's checksums); otherwise it regenerates the
files with the recorded recipe into a cache folder
(`$HAPTIC_CLICK_CACHE`, default `~/.cache/haptic_click`) and loads them.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from .data import DatasetError, HapticDataset
from .fileio import atomic_write_text

STANDARD = {
    "knobs-v1": {"knobs": ("stirrer", "speaker", "fan"), "n_success": 100, "n_failure": 100,
                 "seed": 0, "batch_size": 256},
}
"""Recipes of the standard datasets: `collect(knob, n_success, n_failure, seed, batch_size)`."""

REPO_DATASETS = Path(__file__).resolve().parent.parent / "datasets"


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def cache_dir() -> Path:
    """Folder where regenerated standard datasets are kept."""
    return Path(os.environ.get("HAPTIC_CLICK_CACHE", Path.home() / ".cache" / "haptic_click"))


def build_standard(name: str, out: Path, overwrite: bool = False, progress: bool = True) -> dict:
    """Generate every file of a standard dataset into `out`, plus `manifest.json`.

    Returns:
        the manifest (file name -> sha256, and the recipe).
    """
    from .sim import collect  # the simulator is needed only to regenerate

    recipe = _recipe(name)
    out.mkdir(parents=True, exist_ok=True)
    files, datasets = {}, {}
    for knob in recipe["knobs"]:
        ds = collect(knob, recipe["n_success"], recipe["n_failure"], seed=recipe["seed"],
                     batch_size=recipe["batch_size"], progress=progress)
        ds.meta["dataset"] = name
        ds.meta["command"] = f"haptic-click simulate --standard {name} --out DIR"
        path = ds.save(out / f"{knob}.npz", overwrite=overwrite)
        files[path.name] = sha256(path)
        datasets[knob] = ds
    manifest = {"name": name, "recipe": {k: list(v) if isinstance(v, tuple) else v
                                         for k, v in recipe.items()}, "files": files}
    atomic_write_text(out / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    from .sim.datasheet import datasheet

    atomic_write_text(out / "README.md", datasheet(name, recipe, datasets, files))
    return manifest


def _recipe(name: str) -> dict:
    if name not in STANDARD:
        raise ValueError(f"unknown standard dataset {name!r}; available: {sorted(STANDARD)}")
    return STANDARD[name]


def load_standard(name: str = "knobs-v1", knob: str = "stirrer", progress: bool = False) -> HapticDataset:
    """Load one knob of a standard dataset, regenerating it if the repository copy is absent.

    Args:
        name: dataset name (`knobs-v1`).
        knob: "stirrer", "speaker" or "fan".
        progress: show progress bars when regenerating.

    Raises:
        DatasetError: a file does not match its manifest checksum.
    """
    recipe = _recipe(name)
    if knob not in recipe["knobs"]:
        raise ValueError(f"{name} has no knob {knob!r}; knobs: {list(recipe['knobs'])}")
    for folder in (REPO_DATASETS / name, cache_dir() / name):
        path = folder / f"{knob}.npz"
        manifest = folder / "manifest.json"
        if path.exists() and manifest.exists():
            want = json.loads(manifest.read_text())["files"].get(path.name)
            if want != sha256(path):
                raise DatasetError(f"{path}: checksum does not match {manifest}; regenerate it with "
                                   f"`haptic-click simulate --standard {name} --out {folder} --force`")
            return HapticDataset.load(path)
    folder = cache_dir() / name
    build_standard(name, folder, overwrite=True, progress=progress)
    return HapticDataset.load(folder / f"{knob}.npz")
