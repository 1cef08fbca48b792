"""Reproducible, atomic `.npz` files, and the on-disk format of `HapticDataset` in them.

`save_npz` writes like `np.savez_compressed` but with fixed zip timestamps,
so saving the same arrays twice gives the same bytes, through an exclusive
temp file that replaces the target only once it is complete (`fileio`). `read_npz`
reads with `allow_pickle=False` and turns every kind of damage into one error.

File format: ``.npz`` without pickle, schema version :data:`SCHEMA_VERSION`, keys
``schema_version`` (int64 []), ``n_actions`` (int64 []), ``meta`` (unicode [], JSON text),
``obs actions rewards lengths success`` (as the attributes) and ``truth/<name>``. Zip entries
carry a fixed timestamp, so saving the same dataset twice gives identical bytes.
`write_dataset` and `read_dataset` write and read it.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..store.fileio import atomic_path
from .check import ARRAYS, TRUTH_PREFIX, DatasetError, _err, _scalar_int

if TYPE_CHECKING:
    from .dataset import HapticDataset

SCHEMA_VERSION = 1
"""Version of the dataset file's schema; `read_dataset` refuses any other."""

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def write_npz(fh, arrays: Mapping[str, np.ndarray]) -> None:
    """Write an ``.npz`` into the open binary file ``fh``, with fixed timestamps."""
    with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, value in arrays.items():
            info = zipfile.ZipInfo(key + ".npy", date_time=_ZIP_TIME)
            info.compress_type, info.external_attr = zipfile.ZIP_DEFLATED, 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def save_npz(path: Path, arrays: Mapping[str, np.ndarray], overwrite: bool) -> None:
    """Write ``arrays`` to ``path`` atomically (`fileio.atomic_path`: temp file, fsync, ``os.replace``).

    Raises:
        FileExistsError: ``path`` exists (or appeared meanwhile) and ``overwrite`` is False.
        DiskFullError: the device filled up (``path`` untouched).
    """
    with atomic_path(path, overwrite) as tmp, open(tmp, "wb") as fh:
        write_npz(fh, arrays)


def read_npz(path: str | os.PathLike, error: Callable[[str], Exception]) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` (``allow_pickle=False``).

    Args:
        path: the file.
        error: builds the exception to raise from a message (e.g. ``DatasetError``).
    """
    src, key = str(path), None
    with open(path, "rb") as fh:  # our handle: np.load leaks its own on a broken zip
        if fh.read(4) not in (b"PK\x03\x04", b"PK\x05\x06"):
            raise error(f"{src}: not a .npz dataset (no zip signature)")
        fh.seek(0)
        try:  # damage fails in many ways (zip, zlib, .npy header parsing): all mean corrupt
            with np.load(fh, allow_pickle=False) as npz:
                data = {}
                for key in npz.files:
                    data[key] = npz[key]
        except MemoryError:
            raise
        except Exception as e:
            what = "not a readable .npz" if key is None else f"field '{key}': unreadable"
            raise error(f"{src}: {what} ({type(e).__name__}: {e})") from e
    return data


# ------------------------------------------------------------------ the dataset's file


def write_dataset(ds: "HapticDataset", path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write `ds` to exactly ``path`` in schema :data:`SCHEMA_VERSION` (`HapticDataset.save`).

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
        FileNotFoundError: the folder of ``path`` does not exist.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: already exists; pass overwrite=True to replace it")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"{path}: directory {path.parent} does not exist")
    arrays = {
        "schema_version": np.int64(SCHEMA_VERSION),
        "n_actions": np.int64(ds.n_actions),
        "meta": np.array(json.dumps(ds.meta, sort_keys=True)),
        **{name: getattr(ds, name) for name in ARRAYS},
        **{TRUTH_PREFIX + k: ds.truth[k] for k in sorted(ds.truth)},
    }
    save_npz(path, arrays, overwrite)
    return path


def read_dataset(path: str | os.PathLike) -> dict[str, Any]:
    """The fields of a dataset file, as keyword arguments of `HapticDataset` (`HapticDataset.load`).

    Raises:
        FileNotFoundError: no such file.
        DatasetError: not an ``.npz``, corrupted, unknown schema version, or a missing or unknown field.
    """
    src = str(path)
    if not Path(path).is_file():
        raise FileNotFoundError(f"{src}: no such dataset file")
    data = read_npz(path, DatasetError)
    if "schema_version" not in data:
        raise _err(src, "schema_version", "missing (not a haptic_click dataset?)")
    version = _scalar_int(src, "schema_version", data.pop("schema_version"))
    if version != SCHEMA_VERSION:
        raise _err(
            src, "schema_version", f"unknown version {version} (this version of haptic_click reads {SCHEMA_VERSION})"
        )
    for name in (*ARRAYS, "n_actions"):
        if name not in data:
            raise _err(src, name, "missing")
    n_actions = _scalar_int(src, "n_actions", data.pop("n_actions"))
    meta = data.pop("meta", np.array("{}"))
    if meta.shape != () or meta.dtype.kind != "U":
        raise _err(src, "meta", f"expected a JSON string, got {meta.dtype} {list(meta.shape)}")
    try:
        meta = json.loads(meta.item())
    except ValueError as e:
        raise _err(src, "meta", f"invalid JSON ({e})") from e
    truth = {k[len(TRUTH_PREFIX) :]: data.pop(k) for k in sorted(data) if k.startswith(TRUTH_PREFIX)}
    arrays = {name: data.pop(name) for name in ARRAYS}
    if data:
        raise _err(src, sorted(data)[0], f"unknown field in schema version {SCHEMA_VERSION}")
    return {**arrays, "truth": truth, "meta": meta, "n_actions": n_actions, "source": src}
