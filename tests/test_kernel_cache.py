"""numba's cache of the kernels is emptied when any source of `sim` changes (`sim.kernel_cache`)."""

import os
from pathlib import Path

from haptic_click.sim import kernel_cache
from haptic_click.sim.kernel_cache import STAMP, refresh


def test_refresh_empties_the_cache_only_when_a_source_changed(tmp_path):
    src, cache = tmp_path / "src", tmp_path / "cache"
    src.mkdir()
    (src / "a.py").write_text("x = 1\n")
    (src / "b.py").write_text("y = 2\n")
    sources = lambda: sorted(src.glob("*.py"))  # noqa: E731

    def cached():
        cache.mkdir(exist_ok=True)
        for name in ("a.f-3.py311.nbi", "a.f-3.py311.1.nbc", "b.g-9.py311.nbi"):
            (cache / name).write_bytes(b"machine code")
        (cache / "keep.pyc").write_bytes(b"bytecode")

    cached()
    assert refresh(cache, sources())  # no digest yet: emptied
    assert sorted(p.name for p in cache.iterdir()) == sorted([STAMP, "keep.pyc"])
    cached()
    assert not refresh(cache, sources())  # the same sources: the cache stays
    assert len(list(cache.glob("*.nb?"))) == 3
    (src / "b.py").write_text("y = 3\n")  # a helper in another file changed
    assert refresh(cache, sources())
    assert not list(cache.glob("*.nb?")) and not refresh(cache, sources())


def test_an_unwritable_cache_is_left_alone(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the folder would be")
    assert not refresh(blocker, [tmp_path / "a.py"])


def test_the_kernels_cache_carries_the_digest_of_the_sources():
    from haptic_click.sim import kernel_sense

    kernel_cache.refresh_kernels()
    folder = Path(kernel_sense.step_sense._cache._cache_path)
    sources = Path(kernel_cache.__file__).parent.glob("*.py")
    stamp = folder / STAMP
    if os.access(folder, os.W_OK):  # numba caches here (else it compiles in memory)
        assert stamp.read_text().strip() == kernel_cache.sources_digest(sources)
        assert not kernel_cache.refresh_kernels()
