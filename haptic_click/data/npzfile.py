"""Reproducible, atomic `.npz` files (the on-disk format of `HapticDataset`).

`save_npz` writes like `np.savez_compressed` but with fixed zip timestamps,
so saving the same arrays twice gives the same bytes, through an exclusive
temp file that replaces the target only once it is complete (`fileio`). `read_npz`
reads with `allow_pickle=False` and turns every kind of damage into one error.
"""
from __future__ import annotations

import os
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from ..store.fileio import atomic_path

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
