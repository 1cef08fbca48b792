"""Tests for haptic_click.data: validation, files, splits and batches."""

import json
import struct
import zipfile

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from haptic_click.data import npzfile
from haptic_click.data import SCHEMA_VERSION, DatasetError, HapticDataset


def make_dataset(n=12, T=9, D=44, seed=0, n_success=None):
    """A valid small dataset with per-step and per-episode truth (padding all zeros)."""
    rng = np.random.default_rng(seed)
    lengths = rng.integers(1, T + 1, size=n)
    lengths[0] = T
    mask = np.arange(T) < lengths[:, None]
    obs = rng.uniform(-1, 1, (n, T, D)).astype(np.float32) * mask[..., None]
    actions = np.minimum(np.arange(T) // 3, 2)[None].repeat(n, 0) * mask
    rewards = rng.integers(-1, 2, (n, T)) * mask
    success = np.arange(n) < (n // 2 if n_success is None else n_success)
    truth = {
        "knob_angle": rng.normal(size=(n, T)).astype(np.float32) * mask,
        "click": rng.random((n, T)) < 0.1,
        "click_step": rng.integers(-1, T, n),
        "failure": np.array(["" if s else "slip" for s in success]),
    }
    return HapticDataset(
        obs, actions, rewards, lengths, success, truth, {"knob": "fan", "seed": 0, "command": "test"}, n_actions=3
    )


def assert_same(a, b):
    for name in ("obs", "actions", "rewards", "lengths", "success"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.n_actions == b.n_actions and a.meta == b.meta
    assert sorted(a.truth) == sorted(b.truth)
    for k in a.truth:
        assert a.truth[k].dtype == b.truth[k].dtype, k
        np.testing.assert_array_equal(a.truth[k], b.truth[k], err_msg=k)


def file_arrays(ds):
    """The raw arrays of a dataset file, to be corrupted one field at a time."""
    out = {
        "schema_version": np.int64(SCHEMA_VERSION),
        "n_actions": np.int64(ds.n_actions),
        "meta": np.array(json.dumps(ds.meta)),
    }
    out.update({name: getattr(ds, name).copy() for name in ("obs", "actions", "rewards", "lengths", "success")})
    out.update({f"truth/{k}": v.copy() for k, v in ds.truth.items()})
    return out


# ----------------------------------------------------------------------------- files
def test_round_trip(tmp_path):
    ds = make_dataset()
    path = ds.save(tmp_path / "fan.npz")
    assert path == tmp_path / "fan.npz"
    back = HapticDataset.load(path)
    assert_same(ds, back)
    assert back.truth["failure"].dtype.kind == "U"
    with np.load(path, allow_pickle=False) as z:
        assert int(z["schema_version"]) == SCHEMA_VERSION
        assert json.loads(z["meta"].item()) == ds.meta


def test_save_is_byte_identical(tmp_path):
    ds = make_dataset()
    first = ds.save(tmp_path / "a.npz").read_bytes()
    again = HapticDataset.load(ds.save(tmp_path / "b.npz")).save(tmp_path / "c.npz").read_bytes()
    assert first == (tmp_path / "b.npz").read_bytes() == again


def test_refuses_overwrite_then_overwrites(tmp_path):
    path = tmp_path / "fan.npz"
    make_dataset(seed=1).save(path)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        make_dataset(seed=2).save(path)
    assert_same(HapticDataset.load(path), make_dataset(seed=1))
    make_dataset(seed=2).save(path, overwrite=True)
    assert_same(HapticDataset.load(path), make_dataset(seed=2))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fan.npz"]


def test_failing_write_keeps_old_file_and_leaves_no_temp(tmp_path, monkeypatch):
    path = tmp_path / "fan.npz"
    make_dataset(seed=1).save(path)
    before = path.read_bytes()

    def broken(fh, arrays):
        fh.write(b"PK half a zip")
        raise OSError("disk full")

    monkeypatch.setattr(npzfile, "write_npz", broken)
    with pytest.raises(OSError, match="disk full"):
        make_dataset(seed=2).save(path, overwrite=True)
    with pytest.raises(OSError, match="disk full"):
        make_dataset(seed=2).save(tmp_path / "new.npz")
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fan.npz"]


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.npz"):
        HapticDataset.load(tmp_path / "nope.npz")
    with pytest.raises(FileNotFoundError, match="no_dir"):
        make_dataset().save(tmp_path / "no_dir" / "fan.npz")


def _set(key, value):
    return lambda f: f.__setitem__(key, value(f) if callable(value) else value)


def _drop(key):
    return lambda f: f.pop(key)


T = 9  # padded length of make_dataset()


def _valid(f):
    return np.arange(T) < f["lengths"][:, None]


BAD_FILES = {
    "missing obs": (_drop("obs"), "obs"),
    "missing actions": (_drop("actions"), "actions"),
    "missing rewards": (_drop("rewards"), "rewards"),
    "missing lengths": (_drop("lengths"), "lengths"),
    "missing success": (_drop("success"), "success"),
    "missing n_actions": (_drop("n_actions"), "n_actions"),
    "missing schema": (_drop("schema_version"), "schema_version"),
    "unknown schema": (_set("schema_version", np.int64(99)), "schema_version"),
    "float schema": (_set("schema_version", np.float64(1)), "schema_version"),
    "obs 2-d": (_set("obs", lambda f: f["obs"][:, :, 0]), "obs"),
    "obs strings": (_set("obs", lambda f: f["obs"].astype("U8")), "obs"),
    "obs nan": (_set("obs", lambda f: np.where(np.arange(44) == 3, np.nan, f["obs"])), "obs"),
    "obs inf in padding": (_set("obs", lambda f: np.where(_valid(f)[..., None], f["obs"], np.inf)), "obs"),
    "obs overflows float32": (_set("obs", lambda f: f["obs"].astype(np.float64) * 1e300), "obs"),
    "actions shape": (_set("actions", lambda f: f["actions"][:, :-1]), "actions"),
    "actions range": (_set("actions", lambda f: np.where(np.arange(T) == 2, 5, f["actions"])), "actions"),
    "actions negative": (_set("actions", lambda f: f["actions"] - 1), "actions"),
    "actions fractional": (_set("actions", lambda f: f["actions"] + 0.5), "actions"),
    "actions strings": (_set("actions", lambda f: f["actions"].astype("U2")), "actions"),
    "rewards range": (_set("rewards", lambda f: f["rewards"] * 2 + 1), "rewards"),
    "rewards shape": (_set("rewards", lambda f: f["rewards"][:-1]), "rewards"),
    "rewards fractional": (_set("rewards", lambda f: f["rewards"] * 0.5 + 0.25), "rewards"),
    "lengths zero": (_set("lengths", lambda f: f["lengths"] * 0), "lengths"),
    "lengths beyond T": (_set("lengths", lambda f: f["lengths"] + T), "lengths"),
    "lengths shape": (_set("lengths", lambda f: f["lengths"][:, None]), "lengths"),
    "success shape": (_set("success", lambda f: f["success"][:-1]), "success"),
    "success values": (_set("success", lambda f: f["success"] * 3), "success"),
    "success strings": (_set("success", lambda f: np.where(f["success"], "yes", "maybe")), "success"),
    "n_actions zero": (_set("n_actions", np.int64(0)), "n_actions"),
    "n_actions array": (_set("n_actions", np.array([3])), "n_actions"),
    "truth shape": (_set("truth/knob_angle", lambda f: f["truth/knob_angle"][:, :-1]), "truth/knob_angle"),
    "truth nan": (_set("truth/knob_angle", lambda f: f["truth/knob_angle"] * np.nan), "truth/knob_angle"),
    "truth complex": (_set("truth/click_step", lambda f: f["truth/click_step"] + 1j), "truth/click_step"),
    "truth object": (_set("truth/failure", lambda f: f["truth/failure"].astype(object)), "truth/failure"),
    "meta not json": (_set("meta", np.array("{not json")), "meta"),
    "meta not a dict": (_set("meta", np.array("[1, 2]")), "meta"),
    "meta bytes": (_set("meta", np.array(b"{}")), "meta"),
    "unknown field": (_set("sucess", lambda f: f["success"]), "sucess"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_names_file_and_field(tmp_path, case):
    corrupt, field = BAD_FILES[case]
    arrays = file_arrays(make_dataset())
    corrupt(arrays)
    path = tmp_path / "fan.npz"
    np.savez(path, **arrays)  # pickles object arrays: load must still refuse them
    with pytest.raises(DatasetError) as info:
        HapticDataset.load(path)
    message = str(info.value)
    assert str(path) in message and f"field '{field}'" in message, message
    if case.endswith("in padding"):
        assert "padding must hold valid values" in message, message


def test_bad_file_message_format(tmp_path):
    arrays = file_arrays(make_dataset())
    arrays["actions"][1, 2] = 5
    np.savez(tmp_path / "fan.npz", **arrays)
    expected = r"fan.npz: field 'actions': values must be in \[0, 3\), found 5 \(episode 1, step 2"
    with pytest.raises(DatasetError, match=expected):
        HapticDataset.load(tmp_path / "fan.npz")


@pytest.mark.parametrize("content", [b"", b"hello, not a dataset", b"PK\x03\x04truncated", "npy", 100, 5000])
def test_not_an_npz_or_corrupted(tmp_path, content):
    path = tmp_path / "broken.npz"
    if content == "npy":
        np.save(path.with_suffix(".npy"), np.zeros(3))
        path.with_suffix(".npy").rename(path)
    elif isinstance(content, int):  # damage the compressed obs at this offset
        make_dataset().save(path)
        raw = bytearray(path.read_bytes())
        with zipfile.ZipFile(path) as zf:
            offset = zf.getinfo("obs.npy").header_offset
        name_len, extra_len = struct.unpack("<HH", raw[offset + 26 : offset + 30])
        start = offset + 30 + name_len + extra_len  # first byte of obs's compressed data
        raw[start + content : start + content + 40] = bytes(40)
        path.write_bytes(bytes(raw))
    else:
        path.write_bytes(content)
    with pytest.raises(DatasetError, match="broken.npz"):
        HapticDataset.load(path)


# ------------------------------------------------------------------------ construction
def test_constructor_errors_name_arrays_and_field():
    ds = make_dataset()
    args = dict(obs=ds.obs, actions=ds.actions, rewards=ds.rewards, lengths=ds.lengths, success=ds.success)
    for field, value in [
        ("obs", ds.obs[:0]),
        ("actions", ds.actions.astype(np.float64) + 0.5),
        ("rewards", None),
        ("lengths", ds.lengths + 100),
        ("success", ds.success[:3]),
    ]:
        with pytest.raises(DatasetError, match=f"<arrays>: field '{field}'"):
            HapticDataset(**{**args, field: value})
    with pytest.raises(DatasetError, match="<arrays>: field 'meta'"):
        HapticDataset(**args, meta={"seed": object()})
    with pytest.raises(DatasetError, match="field 'n_actions'"):
        HapticDataset(**args, n_actions=True)
    with pytest.raises(DatasetError, match="field 'truth/x'"):
        HapticDataset(**args, truth={"x": [object(), None] * 6})


def test_castable_dtypes_are_accepted():
    ds = make_dataset()
    back = HapticDataset(
        ds.obs.astype(np.float64),
        ds.actions.astype(np.float32),
        ds.rewards.astype(np.int64),
        ds.lengths.astype(np.int16),
        ds.success.astype(np.uint8),
        ds.truth,
        ds.meta,
    )
    assert_same(ds, back)


def test_from_arrays_ragged_any_width():
    rng = np.random.default_rng(3)
    lens = [5, 11, 1, 8]
    obs = [rng.normal(size=(n, 7)) for n in lens]
    actions = [rng.integers(0, 5, n) for n in lens]
    actions[1][0] = 4
    depth = [rng.random(n) for n in lens]
    truth = {"depth": depth, "who": ["a", "b", "c", "d"]}
    ds = HapticDataset.from_arrays(obs, actions, truth=truth, meta={"sensor": "mine"})
    assert (len(ds), ds.padded_length, ds.obs_dim, ds.n_actions) == (4, 11, 7, 5)
    assert (ds.obs.dtype, ds.actions.dtype, ds.rewards.dtype) == (np.float32, np.int64, np.int8)
    np.testing.assert_array_equal(ds.lengths, lens)
    assert not ds.success.any() and not ds.rewards.any()
    for i, n in enumerate(lens):
        np.testing.assert_allclose(ds.obs[i, :n], obs[i], rtol=1e-6)
        np.testing.assert_array_equal(ds.actions[i, :n], actions[i])
        np.testing.assert_allclose(ds.truth["depth"][i, :n], depth[i])
    assert not ds.obs[~ds.mask].any() and not ds.actions[~ds.mask].any()
    assert ds.truth["who"].tolist() == ["a", "b", "c", "d"]
    with pytest.raises(DatasetError, match="field 'actions': episode 0"):
        HapticDataset.from_arrays(obs, [a[:-1] for a in actions])
    with pytest.raises(DatasetError, match="field 'obs': episode 2"):
        HapticDataset.from_arrays(obs[:2] + [rng.normal(size=(3, 6))], actions[:3])


def test_from_arrays_padded_with_lengths():
    ds = make_dataset(D=3)
    back = HapticDataset.from_arrays(
        ds.obs, ds.actions, ds.rewards, ds.success, ds.truth, ds.meta, n_actions=3, lengths=ds.lengths
    )
    assert_same(ds, back)
    full = HapticDataset.from_arrays(ds.obs, ds.actions)
    assert (full.lengths == ds.padded_length).all() and full.n_actions == 3
    padded_with_minus_one = np.where(ds.mask, ds.actions, -1)
    with pytest.raises(DatasetError, match="padding must hold valid values"):
        HapticDataset.from_arrays(ds.obs, padded_with_minus_one, lengths=ds.lengths, n_actions=3)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(1, 20), min_size=1, max_size=6), st.integers(1, 5), st.integers(0, 2**31))
def test_ragged_round_trip_property(tmp_path_factory, lens, D, seed):
    rng = np.random.default_rng(seed)
    obs = [rng.normal(size=(n, D)).astype(np.float32) for n in lens]
    actions = [rng.integers(0, 3, n) for n in lens]
    rewards = [rng.integers(-1, 2, n) for n in lens]
    ds = HapticDataset.from_arrays(obs, actions, rewards, success=rng.random(len(lens)) < 0.5)
    back = HapticDataset.load(ds.save(tmp_path_factory.mktemp("p") / "d.npz"))
    assert_same(ds, back)
    for i, n in enumerate(lens):
        assert back.lengths[i] == n
        np.testing.assert_array_equal(back.obs[i, :n], obs[i])
        np.testing.assert_array_equal(back.rewards[i, :n], rewards[i])


# ---------------------------------------------------------------- subsets and splits
def test_subset_getitem_summary():
    ds = make_dataset()
    sub = ds[[3, 1]]
    np.testing.assert_array_equal(sub.obs, ds.obs[[3, 1]])
    assert sub.truth["failure"].tolist() == ds.truth["failure"][[3, 1]].tolist()
    assert len(ds[2:5]) == 3 and len(ds[4]) == 1 and len(ds[ds.success]) == 6
    with pytest.raises(ValueError, match="empty"):
        ds[[]]
    s = ds.summary()
    assert s["episodes"] == 12 and s["successes"] == 6 and s["obs_dim"] == 44
    assert s["mean_length"] == pytest.approx(ds.lengths.mean())
    assert "episodes=12" in repr(ds) and "fan" in repr(ds)


def test_split_disjoint_covering_stratified_deterministic():
    ds = make_dataset(n=40, n_success=10)
    ds.truth["id"] = np.arange(40)
    train, val = ds.split(0.2, seed=0)
    ids_t, ids_v = train.truth["id"], val.truth["id"]
    assert len(ids_v) == 8 and not set(ids_t) & set(ids_v)
    assert sorted([*ids_t, *ids_v]) == list(range(40))
    assert val.success.sum() == 2 and train.success.sum() == 8
    again = ds.split(0.2, seed=0)[1].truth["id"]
    np.testing.assert_array_equal(ids_v, again)
    others = [tuple(ds.split(0.2, seed=s)[1].truth["id"]) for s in range(1, 6)]
    assert len(set(others + [tuple(ids_v)])) > 1
    with pytest.raises(ValueError):
        ds.split(1.0)


def test_concat_pads_to_longest():
    a, b = make_dataset(n=3, T=5, seed=1), make_dataset(n=4, T=9, seed=2)
    c = HapticDataset.concat([a, b])
    assert len(c) == 7 and c.padded_length == 9
    np.testing.assert_array_equal(c.obs[:3, :5], a.obs)
    assert not c.obs[:3, 5:].any() and not c.truth["click"][:3, 5:].any()
    np.testing.assert_array_equal(c.lengths, np.r_[a.lengths, b.lengths])
    assert c.truth["failure"].tolist() == a.truth["failure"].tolist() + b.truth["failure"].tolist()
    with pytest.raises(DatasetError, match="field 'obs'"):
        HapticDataset.concat([a, make_dataset(D=7)])
    other = make_dataset()
    other.n_actions = 4
    with pytest.raises(DatasetError, match="field 'n_actions'"):
        HapticDataset.concat([a, other])


# ------------------------------------------------------------------------------ batches
def test_batches_shapes_dtypes_mask():
    ds = make_dataset(n=10)
    seen = []
    for batch in ds.batches(4, seed=0):
        assert set(batch) == {"obs", "actions", "rewards", "mask", "lengths"}
        B, L = batch["actions"].shape
        assert batch["obs"].shape == (B, L, 44) and batch["obs"].dtype == torch.float32
        for key in ("actions", "rewards", "lengths"):
            assert batch[key].dtype == torch.int64, key
        assert batch["mask"].dtype == torch.bool and L == int(batch["lengths"].max())
        assert torch.equal(batch["mask"].sum(1), batch["lengths"])
        seen += batch["lengths"].tolist()
    assert [len(b["lengths"]) for b in ds.batches(4, shuffle=False)] == [4, 4, 2]
    assert [len(b["lengths"]) for b in ds.batches(4, drop_last=True)] == [4, 4]
    assert sorted(seen) == sorted(ds.lengths.tolist())


@given(
    lengths=st.lists(st.integers(1, 60), min_size=1, max_size=90),
    batch=st.integers(1, 9),
    groups=st.integers(1, 5),
    seed=st.integers(0, 2**31),
)
@settings(max_examples=60, deadline=None)
def test_length_grouped_batches_hold_every_sequence_once_and_pad_less(lengths, batch, groups, seed):
    from haptic_click.data.batches import length_grouped

    lengths = np.asarray(lengths)
    order = np.random.default_rng(seed).permutation(len(lengths))
    plain = length_grouped(order, lengths, batch, 1, seed)
    grouped = length_grouped(order, lengths, batch, groups, seed)
    assert [list(b) for b in plain] == [list(order[i : i + batch]) for i in range(0, len(order), batch)]
    assert sorted(np.concatenate(grouped).tolist()) == list(range(len(lengths)))  # each once
    assert sorted(len(b) for b in grouped) == sorted(len(b) for b in plain)  # the same batch sizes
    for start in range(0, len(order), groups * batch):  # a run's batches: its sequences sorted
        run = order[start : start + groups * batch]
        members = [b for b in grouped if set(b) <= set(run)]
        assert sum(len(b) for b in members) == len(run)
        spans = sorted((lengths[b].min(), lengths[b].max()) for b in members)
        assert all(hi <= lo2 for (_, hi), (lo2, _) in zip(spans, spans[1:]))
    padded = lambda bs: sum(len(b) * lengths[b].max() for b in bs)  # noqa: E731
    if len(lengths) % batch == 0:  # equal batches: sorted ones pad the least of any cut of the run
        assert padded(grouped) <= padded(plain)


def test_length_groups_in_datasets_training_and_checks():
    ds = make_dataset(n=40)
    plain = list(ds.batches(4, seed=3))
    grouped = list(ds.batches(4, seed=3, length_groups=5))
    assert list(ds.batches(4, seed=3, length_groups=1))[0]["obs"].equal(plain[0]["obs"])
    assert sum(b["mask"].numel() for b in grouped) <= sum(b["mask"].numel() for b in plain)
    assert sorted(sum((b["lengths"].tolist() for b in grouped), [])) == sorted(ds.lengths.tolist())
    again = list(ds.batches(4, seed=3, length_groups=5))
    assert all(a["obs"].equal(b["obs"]) for a, b in zip(grouped, again))  # seeded: the same every time
    with pytest.raises(ValueError, match="length_groups must be >= 1"):
        next(ds.batches(4, seed=3, length_groups=0))
    with pytest.raises(ValueError, match="int seed"):
        next(ds.batches(4, seed=np.random.default_rng(0), length_groups=2))
    from haptic_click.data.batches import iterate_batches

    as_dict = ds.to_batch()  # a batch dict groups the same way (its own permutation)
    got = list(iterate_batches(as_dict, 4, shuffle=True, seed=3, length_groups=5))
    assert sorted(sum((b["lengths"].tolist() for b in got), [])) == sorted(ds.lengths.tolist())
    assert all(b["mask"].shape[1] == int(b["lengths"].max()) for b in got)


def test_batches_deterministic_and_fresh_memory():
    ds = make_dataset(n=10)
    one = [b["obs"] for b in ds.batches(3, seed=7)]
    two = [b["obs"] for b in ds.batches(3, seed=7)]
    assert all(torch.equal(x, y) for x, y in zip(one, two))
    rng = np.random.default_rng(0)
    first, second = (next(ds.batches(10, seed=rng))["obs"] for _ in range(2))
    assert not torch.equal(first, second)  # a Generator gives a new order on every call
    full = ds.to_batch()
    assert full["obs"].shape == (10, ds.lengths.max(), 44)
    full["obs"].zero_()
    assert ds.obs.any()  # batches never alias the dataset's arrays
    single = ds.to_batch([2])
    np.testing.assert_array_equal(single["obs"][0].numpy(), ds.obs[2, : ds.lengths[2]])


def test_atomic_writes_get_the_mode_of_a_plain_open(tmp_path):
    import os
    import stat

    from haptic_click.store.fileio import atomic_write_text

    old = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "run.json", "{}")
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode) == 0o644


# ------------------------------------------------------------- your own recordings (issue #15)
def _arrays(ds):
    return dict(obs=ds.obs, actions=ds.actions, rewards=ds.rewards, lengths=ds.lengths, success=ds.success)


def test_continuous_actions_are_float_vectors(tmp_path):
    ds = make_dataset()
    vec = np.random.default_rng(0).normal(size=(*ds.actions.shape, 3))
    c = HapticDataset(**{**_arrays(ds), "actions": vec}, n_actions=None)
    assert c.continuous_actions and c.action_kind == "continuous" and c.n_actions == 3
    assert c.actions.dtype == np.float32 and c.actions.shape == vec.shape
    back = HapticDataset.load(c.save(tmp_path / "c.npz"))
    np.testing.assert_array_equal(back.actions, c.actions)
    assert back.continuous_actions and c.subset([0, 1]).actions.shape[2] == 3
    assert c.to_batch()["actions"].dtype == torch.float32
    with pytest.raises(DatasetError, match="field 'n_actions': 5 given, but the continuous actions have width 3"):
        HapticDataset(**{**_arrays(ds), "actions": vec}, n_actions=5)
    with pytest.raises(DatasetError, match="field 'actions'.*continuous actions .* go as floats"):
        HapticDataset(**{**_arrays(ds), "actions": vec[..., 0]})  # floats [N, T]: phases expected
    with pytest.raises(DatasetError, match="<concat>: field 'actions'"):
        HapticDataset.concat([ds, c])
    ragged = HapticDataset.from_arrays([np.zeros((4, 2)), np.zeros((6, 2))], [np.ones((4, 3)) * 0.5, np.ones((6, 3))])
    assert ragged.actions.shape == (2, 6, 3) and ragged.n_actions == 3


def test_success_from_text_and_bad_text():
    ds = make_dataset()
    text = np.where(ds.success, " True", "0")
    assert (HapticDataset(**{**_arrays(ds), "success": text}).success == ds.success).all()
    with pytest.raises(DatasetError, match=r"field 'success': values must be booleans .*found 'maybe' \(episode 1"):
        HapticDataset(**{**_arrays(ds), "success": np.array(["yes", "maybe"] * (len(ds) // 2))})


def test_rewards_error_points_to_truth_for_other_flags():
    ds = make_dataset()
    with pytest.raises(DatasetError, match="field 'rewards'.*belong in truth"):
        HapticDataset(**{**_arrays(ds), "rewards": ds.rewards * 2})
    dropped = np.arange(len(ds)) % 3 == 0
    assert (HapticDataset(**_arrays(ds), truth={"dropped": dropped}).truth["dropped"] == dropped).all()


def test_meta_takes_numpy_scalars_and_arrays_alike():
    ds = HapticDataset(
        **_arrays(make_dataset()),
        meta={"seed": np.int64(1), "rate": np.float64(40.0), "ok": np.bool_(True), "cols": np.arange(2)},
    )
    assert ds.meta == {"seed": 1, "rate": 40.0, "ok": True, "cols": [0, 1]}
    assert type(ds.meta["seed"]) is int


def test_from_arrays_reports_a_guessed_n_actions():
    obs, actions = [np.zeros((3, 2))], [np.array([0, 1, 1])]
    with pytest.warns(UserWarning, match=r"n_actions not given; using max\(actions\) \+ 1 = 2"):
        assert HapticDataset.from_arrays(obs, actions).n_actions == 2
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert HapticDataset.from_arrays(obs, actions, n_actions=3).n_actions == 3


def test_with_obs_keeps_everything_else():
    ds = make_dataset()
    other = ds.with_obs(ds.obs[..., :2] * 10)
    assert other.obs_dim == 2 and (other.actions == ds.actions).all() and other.meta == ds.meta
    assert sorted(other.truth) == sorted(ds.truth)


def test_split_by_group_keeps_windows_of_a_recording_together():
    ds = make_dataset()
    n = len(ds)
    group = np.array([f"rec{i // 3}" for i in range(n)])
    ds = HapticDataset(**_arrays(ds), truth={"recording": group})
    for seed in range(5):
        train, val = ds.split(0.3, seed=seed, by="recording")
        a, b = set(train.truth["recording"]), set(val.truth["recording"])
        assert a and b and not a & b and len(train) + len(val) == n
        assert len(val) >= round(0.3 * n)
    with pytest.raises(ValueError, match=r"split\(by='nope'\): no per-episode truth field"):
        ds.split(0.3, by="nope")
