"""The standard dataset knobs-v2: repository copy, checksums, regeneration into the cache."""
import json
import shutil

import numpy as np
import pytest

import haptic_click.data.standard as std
from haptic_click import DatasetError, HapticDataset, load_standard

REPO = std.REPO_DATASETS / "knobs-v2"  # the repository copy (captured before any monkeypatch)


def test_repository_copy_matches_its_manifest():
    folder = std.REPO_DATASETS / "knobs-v2"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert set(manifest["files"]) == {"stirrer.npz", "speaker.npz", "fan.npz"}
    for name, digest in manifest["files"].items():
        assert std.sha256(folder / name) == digest
    ds = load_standard("knobs-v2", "fan")
    assert int(ds.success.sum()) >= 100 and int((~ds.success).sum()) >= 100
    assert sum((folder / n).stat().st_size for n in manifest["files"]) <= 15 * 2**20


def test_regenerates_into_the_cache_byte_for_byte(tmp_path, monkeypatch):
    monkeypatch.setattr(std, "REPO_DATASETS", tmp_path / "absent")
    monkeypatch.setenv("HAPTIC_CLICK_CACHE", str(tmp_path / "cache"))
    ds = load_standard("knobs-v2", "speaker")
    cached = tmp_path / "cache" / "knobs-v2"
    want = json.loads((REPO / "manifest.json").read_text())
    got = json.loads((cached / "manifest.json").read_text())
    assert got["files"] == want["files"]  # the recorded recipe reproduces the files
    ref = HapticDataset.load(REPO / "speaker.npz")
    np.testing.assert_array_equal(ds.obs, ref.obs)
    assert (cached / "README.md").read_text().startswith("# knobs-v2")


def test_a_corrupted_file_is_refused_with_its_name(tmp_path, monkeypatch):
    src = REPO
    dst = tmp_path / "knobs-v2"
    shutil.copytree(src, dst)
    with open(dst / "stirrer.npz", "r+b") as fh:
        fh.seek(100)
        fh.write(b"\x00\x01\x02")
    monkeypatch.setattr(std, "REPO_DATASETS", tmp_path)
    with pytest.raises(DatasetError, match="stirrer.npz"):
        load_standard("knobs-v2", "stirrer")


def test_unknown_names_are_errors():
    with pytest.raises(ValueError, match="knobs-v9"):
        load_standard("knobs-v9", "stirrer")
    with pytest.raises(ValueError, match="toaster"):
        load_standard("knobs-v2", "toaster")
