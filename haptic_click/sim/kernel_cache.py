"""numba's disk cache of the simulator's kernels, kept in step with their sources.

numba checks a cached function against its own file only (its modification time and size).
The kernels call helpers in other files (`pcg64.standard_normals`, `kernel_physics._rint`) and
freeze other files' constants (`columns.py`), so after a change to one of those (an edit, a
`git pull` of an editable install) the callers' cached machine code would still hold the old
helper. `refresh` keeps a digest of every source file of the package's `sim` folder next to the
cache and empties the cache when the digest changes; the next call compiles afresh (once).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Iterable

STAMP = "haptic_click_sim_sources.sha256"
"""The file, in the cache folder, that holds the digest of the sources the cache was built from."""


def sources_digest(sources: Iterable[Path]) -> str:
    """SHA-256 over the files' names and bytes, in name order."""
    h = hashlib.sha256()
    for path in sorted(Path(p) for p in sources):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def refresh(cache_dir: Path | str, sources: Iterable[Path]) -> bool:
    """Empty `cache_dir` of numba's cache files (``*.nbi``, ``*.nbc``) if `sources` changed since.

    Args:
        cache_dir: the folder numba caches the kernels in (it may not exist yet).
        sources: the files whose change makes the cache stale.

    Returns:
        True if the cache was emptied (or had no digest yet), False if it was up to date.
        A folder that cannot be written is left alone (False): numba then compiles in memory.
    """
    cache_dir = Path(cache_dir)
    digest = sources_digest(sources)
    stamp = cache_dir / STAMP
    try:
        if stamp.read_text().strip() == digest:
            return False
    except OSError:
        pass  # no digest yet
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        for path in list(cache_dir.glob("*.nbi")) + list(cache_dir.glob("*.nbc")):
            path.unlink(missing_ok=True)
        tmp = cache_dir / f"{STAMP}.{os.getpid()}.tmp"
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True


def refresh_kernels() -> bool:
    """`refresh` for this package's compiled simulator: its cache folder, every ``.py`` file of `sim`.

    The folder is the one numba chose for `kernel_sense.step_sense` (next to the sources, or under
    ``NUMBA_CACHE_DIR`` / the user's cache); nothing is done if numba does not say.
    """
    from . import kernel_sense

    cache = getattr(getattr(kernel_sense.step_sense, "_cache", None), "_cache_path", None)
    if cache is None:
        return False
    return refresh(cache, Path(__file__).parent.glob("*.py"))
