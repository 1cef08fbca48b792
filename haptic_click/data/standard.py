"""The standard dataset `knobs-v2`: where it lives, how it was made, how to load it.

`load_standard` reads `datasets/knobs-v2/<knob>.npz` from the repository when
it is there (checking the manifest's checksums); otherwise it regenerates the
files with the recorded recipe into a cache folder
(`$HAPTIC_CLICK_CACHE`, default `~/.cache/haptic_click`) and loads them.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

from ..sim.knobs import KNOB_NAMES
from ..store.fileio import atomic_write_text, sha256_file
from .collection import collect
from .dataset import DatasetError, HapticDataset

DEFAULT = "knobs-v2"
"""The standard dataset of `load_standard`, `reproduce` and the notebooks."""

STANDARD = {"knobs-v2": {"knobs": KNOB_NAMES, "n_success": 200, "n_failure": 200, "seed": 0, "batch_size": 256}}
"""Recipes of the standard datasets: `collect(knob, n_success, n_failure, seed, batch_size)`."""

CALIBRATION_EPISODES = 400
"""Fresh evaluation episodes per knob of the datasheet's calibration table."""

REPO_DATASETS = Path(__file__).resolve().parents[2] / "datasets"


sha256 = sha256_file
"""Hex SHA-256 of a file (`haptic_click.store.fileio.sha256_file`)."""


def cache_dir() -> Path:
    """Folder where regenerated standard datasets are kept."""
    return Path(os.environ.get("HAPTIC_CLICK_CACHE", Path.home() / ".cache" / "haptic_click"))


def build_standard(
    name: str,
    out: Path,
    overwrite: bool = False,
    progress: bool = True,
    calibrate: Callable[[dict[str, HapticDataset]], dict] | None = None,
) -> dict:
    """Generate every file of a standard dataset into `out`, plus `manifest.json` and `README.md`.

    Args:
        name: a key of `STANDARD`.
        out: folder to write into.
        overwrite: replace existing files.
        progress: show progress bars.
        calibrate: a function knob -> dataset ↦ calibration table whose result goes into the
            datasheet (`haptic_click.evaluate.calibrate_standard`: blind timer, click oracle, chance
            and the threshold detector on 400 fresh episodes per knob, a few minutes; the command
            line passes it); None: the datasheet says where to find it. ``True`` (that function)
            and ``False`` (None) are deprecated spellings.

    Returns:
        the manifest (file name -> sha256, and the recipe).
    """
    recipe = _recipe(name)
    out.mkdir(parents=True, exist_ok=True)
    files, datasets = {}, {}
    for knob in recipe["knobs"]:
        ds = collect(
            knob,
            recipe["n_success"],
            recipe["n_failure"],
            seed=recipe["seed"],
            batch_size=recipe["batch_size"],
            progress=progress,
        )
        ds.meta["dataset"] = name
        ds.meta["command"] = f"haptic-click simulate --standard {name} --out DIR"
        path = ds.save(out / f"{knob}.npz", overwrite=overwrite)
        files[path.name] = sha256(path)
        datasets[knob] = ds
    manifest = {
        "name": name,
        "recipe": {k: list(v) if isinstance(v, tuple) else v for k, v in recipe.items()},
        "files": files,
    }
    atomic_write_text(out / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    from .datasheet import datasheet

    if isinstance(calibrate, bool):  # deprecated: the data layer does not run closed loops itself
        from .._moved import moved_attribute

        calibrate = moved_attribute(__name__, "calibrate_standard") if calibrate else None
    calibration = calibrate(datasets) if calibrate is not None else None
    atomic_write_text(out / "README.md", datasheet(name, recipe, datasets, files, calibration))
    return manifest


def _recipe(name: str) -> dict:
    if name not in STANDARD:
        raise ValueError(f"unknown standard dataset {name!r}; available: {sorted(STANDARD)}")
    return STANDARD[name]


def load_standard(name: str = DEFAULT, knob: str = "stirrer", progress: bool = False) -> HapticDataset:
    """Load one knob of a standard dataset, regenerating it if the repository copy is absent.

    Args:
        name: dataset name (`knobs-v2`).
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
                raise DatasetError(
                    f"{path}: checksum does not match {manifest}; regenerate it with "
                    f"`haptic-click simulate --standard {name} --out {folder} --force`"
                )
            return HapticDataset.load(path)
    folder = cache_dir() / name
    build_standard(name, folder, overwrite=True, progress=progress)
    return HapticDataset.load(folder / f"{knob}.npz")


def dataset_for_seed(knob: str, seed: int, name: str = DEFAULT, progress: bool = False) -> HapticDataset:
    """The data of one seed of a multi-seed experiment: seed 0 is the standard dataset, any other
    seed a fresh collection of the same size with that seed (`haptic_click.data.collect`).

    Args:
        knob: knob name.
        seed: the experiment's seed (>= 0).
        name: the standard dataset whose recipe sets the size.
        progress: show progress bars.
    """
    if seed == 0:
        return load_standard(name, knob, progress=progress)
    recipe = _recipe(name)
    return collect(
        knob, recipe["n_success"], recipe["n_failure"], seed=seed, batch_size=recipe["batch_size"], progress=progress
    )


def __getattr__(name: str):  # names that left this module (one release)
    from .._moved import moved_attribute

    return moved_attribute(__name__, name)
