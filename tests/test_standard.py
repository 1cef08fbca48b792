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


def test_regenerates_into_the_cache_as_recorded(tmp_path, monkeypatch):
    monkeypatch.setattr(std, "REPO_DATASETS", tmp_path / "absent")
    monkeypatch.setenv("HAPTIC_CLICK_CACHE", str(tmp_path / "cache"))
    ds = load_standard("knobs-v2", "speaker")
    cached = tmp_path / "cache" / "knobs-v2"
    want = json.loads((REPO / "manifest.json").read_text())
    got = json.loads((cached / "manifest.json").read_text())
    ref = HapticDataset.load(REPO / "speaker.npz")
    if got["files"] != want["files"]:
        # Byte for byte on the machine that made the copy; another CPU's vector maths may round a
        # float32 value of the truth or the frames one unit in the last place differently (seen here:
        # one contact torque). The recipe must still give the same labels, phases and outcomes, and
        # the same floats to rounding.
        assert set(got["files"]) == set(want["files"])
        assert ds.meta == ref.meta  # the recipe's bookkeeping too (episodes run: `collect`'s batches)
        for name in ("actions", "rewards", "lengths", "success"):
            np.testing.assert_array_equal(getattr(ds, name), getattr(ref, name), err_msg=name)
        np.testing.assert_allclose(ds.obs, ref.obs, rtol=1e-5, atol=1e-6)
        assert set(ds.truth) == set(ref.truth)
        for key, value in ref.truth.items():
            if np.issubdtype(np.asarray(value).dtype, np.floating):
                np.testing.assert_allclose(ds.truth[key], value, rtol=1e-5, atol=1e-6, err_msg=key)
            else:
                np.testing.assert_array_equal(ds.truth[key], value, err_msg=key)
    else:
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
