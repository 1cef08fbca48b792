"""Your own recordings (issue #15): CSV import, alignment, resampling, dedupe, normalisers, errors."""

from __future__ import annotations

import csv
import json
import warnings

import numpy as np
import pytest

from haptic_click.data import DatasetError, HapticDataset
from haptic_click.data.normalise import GraspRelative, ZScore, check_scale, load_normaliser
from haptic_click.data.recordings import load_recordings

D = 5


def write_csv(path, header, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def robot_log(root, n=4, T=12, repeat=1, off_by_one=True, seed=0):
    """n recordings, each a folder with tactile.csv (raw counts, each reading `repeat` times) and robot.csv."""
    rng = np.random.default_rng(seed)
    truth = []
    for i in range(n):
        reads = rng.uniform(14000, 51000, (T, D)).round()
        tact = np.repeat(reads, repeat, 0)
        t = np.arange(len(tact)) / (10.0 * repeat)
        vel = rng.normal(size=(len(tact), 2))
        write_csv(
            root / f"rec{i:02d}" / "tactile.csv", ["t", *(f"txl{j}" for j in range(D))], np.column_stack([t, tact])
        )
        m = len(tact) - (1 if off_by_one and i % 2 else 0)  # the robot log is one row short
        write_csv(
            root / f"rec{i:02d}" / "robot.csv",
            ["time", "qd0", "qd1", "grip", "ok", "dropped"],
            [[t[k], *vel[k], 0.08, "True" if i % 2 else "False", i == 3] for k in range(m)],
        )
        truth.append((reads, vel, m))
    return truth


def test_folder_per_recording_joined_trimmed_with_globs_text_success_and_fields(tmp_path):
    truth = robot_log(tmp_path)
    ds = HapticDataset.from_csv(tmp_path, obs="txl*", actions="qd*", success="ok", fields="dropped")
    assert len(ds) == 4 and ds.obs_dim == D and ds.continuous_actions and ds.n_actions == 2
    assert ds.lengths.tolist() == [m for _, _, m in truth]  # cut to the shortest file
    np.testing.assert_allclose(ds.obs[1, : ds.lengths[1]], truth[1][0][: ds.lengths[1]])
    np.testing.assert_allclose(ds.actions[0, :12], truth[0][1], rtol=1e-6)
    assert ds.success.tolist() == [False, True, False, True]
    assert ds.truth["recording"].tolist() == ["rec00", "rec01", "rec02", "rec03"]
    assert ds.truth["dropped"].tolist() == ["False", "False", "False", "True"]
    assert ds.meta["columns"]["obs"] == [f"txl{j}" for j in range(D)]


def test_dedupe_removes_repeated_sensor_rows(tmp_path):
    truth = robot_log(tmp_path, repeat=4, off_by_one=False)
    ds = load_recordings(tmp_path, "txl*", "qd0,qd1", dedupe=True)
    assert (ds.lengths == 12).all()
    np.testing.assert_allclose(ds.obs[2], truth[2][0])
    np.testing.assert_allclose(ds.actions[2], truth[2][1][::4], rtol=1e-6)  # the row where the sensor updated


def test_time_join_and_resampling(tmp_path):
    rec = tmp_path / "a"
    write_csv(rec / "1_tactile.csv", ["t", "x"], [[k * 0.025, k] for k in range(40)])  # 40 Hz
    write_csv(rec / "2_robot.csv", ["t", "v"], [[0.01 + k * 0.1, 10 * k] for k in range(10)])  # 10 Hz, later start
    ds = load_recordings(tmp_path, "x", "v", time="t", rate=10.0)
    # grid from the latest start (0.01) to the earliest end (0.91) at 10 Hz; each file's last row at or before
    assert ds.lengths.tolist() == [10]
    assert ds.obs[0, :, 0].tolist() == [0, 4, 8, 12, 16, 20, 24, 28, 32, 36]
    assert ds.actions[0, :, 0].tolist() == [10 * k for k in range(10)]
    ds = load_recordings(tmp_path, "x", "v", time="t")  # the clock of the first file in name order
    assert ds.lengths.tolist() == [36] and ds.obs[0, :2, 0].tolist() == [1, 2]
    assert ds.actions[0, :5, 0].tolist() == [0, 0, 0, 0, 10]


def test_one_csv_per_recording_and_discrete_phases(tmp_path):
    for i in range(3):
        write_csv(
            tmp_path / f"ep{i}.csv",
            ["o1", "o2", "phase", "r"],
            [[k, -k, min(k // 3, 2), 1 if k == 5 and i else 0] for k in range(6 + i)],
        )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = load_recordings(tmp_path, "o1,o2", "phase", rewards="r", discrete_actions=True, n_actions=3)
    assert not ds.continuous_actions and ds.n_actions == 3 and ds.lengths.tolist() == [6, 7, 8]
    assert ds.actions[2, :8].tolist() == [0, 0, 0, 1, 1, 1, 2, 2] and ds.rewards[1, 5] == 1
    single = load_recordings(tmp_path / "ep1.csv", "o*", "phase", discrete_actions=True, n_actions=3)
    assert len(single) == 1 and single.truth["recording"].tolist() == ["ep1"]


@pytest.mark.parametrize(
    "case",
    ["pattern", "number", "rows apart", "success varies", "rate without time", "duplicate column", "reward range"],
)
def test_errors_are_one_line_naming_file_and_field(tmp_path, case):
    robot_log(tmp_path, n=2)
    rec = tmp_path / "rec00"
    kw = dict(obs="txl*", actions="qd*")
    if case == "pattern":
        kw["obs"], want = "txr*", "rec00: field 'obs': no column matches 'txr\\*'"
    elif case == "number":
        rows = list(csv.reader(open(rec / "robot.csv")))
        rows[3][1] = "n/a"
        write_csv(rec / "robot.csv", rows[0], rows[1:])
        want = "rec00: field 'actions': column 'qd0', data row 3: 'n/a' is not a number"
    elif case == "rows apart":
        rows = list(csv.reader(open(rec / "robot.csv")))
        write_csv(rec / "robot.csv", rows[0], rows[1:-4])
        want = "robot.csv: field 'rows': 8 rows, but tactile.csv has 12: more than max_trim=2"
    elif case == "success varies":
        rows = list(csv.reader(open(rec / "robot.csv")))
        rows[2][4] = "True"
        write_csv(rec / "robot.csv", rows[0], rows[1:])
        kw["success"], want = "ok", "rec00: field 'success': column 'ok' must hold one value per recording"
    elif case == "rate without time":
        kw["rate"], want = 10.0, "robot.csv: field 'time': resampling to a rate needs a time column"
    elif case == "duplicate column":
        write_csv(rec / "extra.csv", ["qd0"], [[0]] * 12)
        want = "robot.csv: field 'header': column 'qd0' is also in extra.csv"
    else:
        kw["rewards"], want = "grip", r"field 'rewards': values must be integers.*\[episode 0 = recording 'rec00'\]"
    with pytest.raises(DatasetError, match=want) as info:
        load_recordings(tmp_path, **kw)
    assert "\n" not in str(info.value)


# ----------------------------------------------------------------------------- normalisers
def raw_dataset(tmp_path):
    robot_log(tmp_path, n=6, T=20, off_by_one=False)
    return load_recordings(tmp_path, "txl*", "qd*", success="ok")


@pytest.mark.parametrize("cls", [ZScore, lambda: GraspRelative(grasp_frames=3)], ids=["zscore", "grasp"])
def test_normaliser_fit_on_train_applies_to_any_split_and_stream(tmp_path, cls):
    ds = raw_dataset(tmp_path)
    assert check_scale(ds) is not None and "99th percentile" in check_scale(ds)
    train, val = ds.split(0.3, seed=0)
    norm = cls().fit(train)
    tn, vn = norm(train), norm(val)
    assert check_scale(tn) is None and check_scale(vn) is None
    assert (vn.actions == val.actions).all() and vn.truth["recording"].tolist() == val.truth["recording"].tolist()
    frames = tn.obs[tn.mask]
    if isinstance(norm, ZScore):
        np.testing.assert_allclose(frames.mean(0), 0, atol=1e-4)
        np.testing.assert_allclose(frames.std(0), 1, atol=1e-3)
    else:
        assert np.quantile(np.abs(frames), 0.99, axis=0) == pytest.approx(1.0, abs=1e-4)
    live = norm.stream(len(val))
    online = np.stack([live.step(val.obs[:, t]) for t in range(val.padded_length)], 1)
    np.testing.assert_allclose(online, vn.obs, rtol=1e-5, atol=1e-5)
    path = norm.save(tmp_path / "norm.json")
    with pytest.raises(FileExistsError):
        norm.save(path)
    np.testing.assert_array_equal(load_normaliser(path)(val).obs, vn.obs)


def test_normaliser_errors(tmp_path):
    ds = raw_dataset(tmp_path)
    with pytest.raises(ValueError, match="ZScore: not fitted"):
        ZScore()(ds)
    with pytest.raises(ValueError, match="ZScore: field 'obs': fitted on 5 channels, got 3"):
        ZScore().fit(ds).transform(np.zeros((2, 4, 3)))
    bad = tmp_path / "bad.json"
    bad.write_text(
        json.dumps({"format": "haptic_click.normaliser", "kind": "zscore", "min_std": 1e-6, "mean": [0, 1], "std": [1]})
    )
    with pytest.raises(ValueError, match="bad.json: field 'std': expected a finite list of 2 numbers"):
        load_normaliser(bad)
