"""The `haptic-click` command, through its real console script where it matters.

The main chain (simulate -> train -> evaluate prediction -> qlearn -> evaluate
closed-loop) and `reproduce` run as subprocesses of the installed
`haptic-click` script; `reproduce` starts first, in the background, and runs
while the other tests do. Error paths that need no real work run in-process
through `haptic_click.cli.main` (what the console script calls), which keeps
the file within its time budget.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from haptic_click import cli
from haptic_click.data import HapticDataset
from haptic_click.sim.stats import wilson_interval

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
ROWS = ("chance", "timer", "threshold", "non_recurrent", "lstm", "ours_paper", "ours_no_explore", "ours", "oracle")
PRED_MODELS = ("chance", "last_frame", "non_recurrent", "lstm", "ours", "ours_paper")
HORIZONS = ("1", "5", "10")


def run_cli(*args, cwd=None, timeout=600) -> subprocess.CompletedProcess:
    """Run the installed console script."""
    exe = shutil.which("haptic-click")
    assert exe, "the haptic-click console script is not installed"
    return subprocess.run([exe, *map(str, args)], capture_output=True, text=True, env=ENV, cwd=cwd, timeout=timeout)


def in_process(argv, capsys) -> tuple[int, str, str]:
    """`cli.main(argv)` with argparse's SystemExit turned into a return code."""
    capsys.readouterr()
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as e:
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


def error_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.strip()]


def assert_clean_error(rc, err, one_line=True):
    """Exit status 2, no traceback, one error line (and, with one_line, nothing else on stderr)."""
    assert rc == 2, (rc, err)
    assert "Traceback" not in err, err
    lines = error_lines(err)
    assert sum("error:" in line for line in lines) == 1 and "error:" in lines[-1], err
    if one_line:
        assert len(lines) == 1, f"expected a one-line error, got {len(lines)} lines:\n{err}"


# -- shared work: a tiny dataset, a run, its Q-network; reproduce in the background ---------------


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("cli")


class Background:
    """A console-script run started now and collected later."""

    def __init__(self, args, cwd):
        exe = shutil.which("haptic-click")
        self.proc = subprocess.Popen(
            [exe, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=cwd
        )
        self.result = None

    def wait(self, timeout=600):
        if self.result is None:
            out, err = self.proc.communicate(timeout=timeout)
            self.result = (self.proc.returncode, out, err)
        return self.result

    def stop(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()


REPRO_ARGS = (
    "reproduce",
    "--quick",
    "--knobs",
    "stirrer",
    "--episodes",
    "5",
    "--epochs",
    "1",
    "--q-iterations",
    "2",
    "--data-episodes",  # the standard data's size (the presets collect four times as many)
    "200",
    "--quiet",
)


@pytest.fixture(scope="module")
def reproduce_job(work):
    out = work / "repro"
    job = Background([*REPRO_ARGS, "--out", out], cwd=work)
    yield job, out
    job.stop()


@pytest.fixture(scope="module")
def dataset(work, request):
    if "PYTEST_XDIST_WORKER" not in os.environ:  # serial run: start reproduce now, it runs alongside
        request.getfixturevalue("reproduce_job")  # (under xdist the other worker gives the overlap)
    path = work / "d.npz"
    proc = run_cli(
        "simulate", "--knob", "stirrer", "--success", 6, "--failure", 4, "--seed", 3, "--quiet", "--out", path, cwd=work
    )
    assert proc.returncode == 0, proc.stderr
    return path, proc


@pytest.fixture(scope="module")
def run_dir(work, dataset):
    run = work / "run"
    proc = run_cli("train", "--model", "lstm", "--epochs", 1, "--data", dataset[0], "--out", run, "--quiet", cwd=work)
    assert proc.returncode == 0, proc.stderr
    return run, proc


@pytest.fixture(scope="module")
def q_run(run_dir):
    run = run_dir[0]
    proc = run_cli("qlearn", "--run", run, "--iterations", 2, "--quiet")
    assert proc.returncode == 0, proc.stderr
    return run, proc


# -- simulate --------------------------------------------------------------------------------------


def test_simulate_writes_a_dataset(dataset):
    path, proc = dataset
    ds = HapticDataset.load(path)
    assert len(ds) == 10 and int(ds.success.sum()) == 6
    assert ds.meta["knob"] == "stirrer" and ds.meta["seed"] == 3
    assert ds.meta["command"].startswith("haptic-click simulate")
    summary = json.loads(proc.stdout)
    assert summary["episodes"] == 10 and summary["successes"] == 6 and summary["path"] == str(path)
    assert "Traceback" not in proc.stderr


def test_simulate_refuses_to_overwrite_without_force(dataset, work, capsys):
    path, _ = dataset
    before = path.read_bytes()
    proc = run_cli("simulate", "--knob", "stirrer", "--success", 1, "--failure", 1, "--quiet", "--out", path)
    assert_clean_error(proc.returncode, proc.stderr)
    assert "exists" in proc.stderr and "--force" in proc.stderr
    assert proc.stdout == ""
    assert path.read_bytes() == before
    # --force rewrites it, and the same seed gives the same episodes
    copy = work / "again.npz"
    shutil.copy(path, copy)
    rc, _, err = in_process(
        [
            "simulate",
            "--knob",
            "stirrer",
            "--success",
            6,
            "--failure",
            4,
            "--seed",
            3,
            "--quiet",
            "--out",
            copy,
            "--force",
        ],
        capsys,
    )
    assert rc == 0, err
    a, b = HapticDataset.load(path), HapticDataset.load(copy)
    for name in ("obs", "actions", "rewards", "lengths", "success"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_simulate_records_its_own_command(work, capsys):
    path = work / "cmd.npz"
    argv = ["simulate", "--knob", "stirrer", "--success", 1, "--failure", 1, "--seed", 4, "--quiet", "--out", path]
    rc, _, err = in_process(argv, capsys)
    assert rc == 0, err
    assert HapticDataset.load(path).meta["command"] == " ".join(["haptic-click", *map(str, argv)])


def test_negative_count_through_the_console_script(work):
    proc = run_cli("simulate", "--knob", "stirrer", "--success", -1, "--out", work / "neg.npz")
    assert_clean_error(proc.returncode, proc.stderr, one_line=False)
    assert "--success" in proc.stderr and not (work / "neg.npz").exists()


# Errors found by our own checks (CLIError, ValueError, OSError): exactly one line.
OWN_ERRORS = {
    "out_not_npz": ["simulate", "--knob", "stirrer", "--out", "{w}/x.txt"],
    "out_folder_missing": ["simulate", "--knob", "stirrer", "--out", "{w}/no/such/x.npz"],
    "no_knob": ["simulate", "--out", "{w}/x.npz"],
    "zero_episodes": ["simulate", "--knob", "stirrer", "--success", 0, "--failure", 0, "--out", "{w}/z.npz"],
    "missing_data": ["train", "--data", "{w}/missing.npz", "--out", "{w}/r1"],
    "not_a_dataset": ["train", "--data", "{w}/junk.npz", "--out", "{w}/r2"],
    "view_bad_episode": ["view", "--knob", "stirrer", "--episode", 100000],
}
# Errors argparse finds (unknown choice, bad number): it prints its usage block before the error.
PARSER_ERRORS = {
    "negative_success": ["simulate", "--knob", "stirrer", "--success", -1, "--out", "{w}/x.npz"],
    "negative_failure": ["simulate", "--knob", "stirrer", "--failure", -2, "--out", "{w}/x.npz"],
    "negative_seed": ["simulate", "--knob", "stirrer", "--seed", -1, "--out", "{w}/x.npz"],
    "unknown_knob": ["simulate", "--knob", "doorbell", "--out", "{w}/x.npz"],
    "zero_epochs": ["train", "--epochs", 0, "--out", "{w}/r3"],
    "unknown_model": ["train", "--model", "gru", "--out", "{w}/r4"],
    "zero_episodes_eval": ["evaluate", "closed-loop", "--run", "{w}", "--episodes", 0],
    "zero_iterations": ["qlearn", "--run", "{w}", "--iterations", 0],
    "reproduce_unknown_knob": ["reproduce", "--knobs", "moon", "--out", "{w}/rr"],
    "reproduce_negative_episodes": ["reproduce", "--episodes", -5, "--out", "{w}/rr"],
    "reproduce_zero_data_episodes": ["reproduce", "--data-episodes", 0, "--out", "{w}/rr"],
    "reproduce_zero_workers": ["reproduce", "--workers", 0, "--out", "{w}/rr"],
    "view_negative_port": ["view", "--port", -1],
    "unknown_command": ["fly"],
}


def _argv(template, work):
    return [str(a).replace("{w}", str(work)) for a in template]


@pytest.mark.parametrize("case", list(OWN_ERRORS))
def test_bad_arguments_give_a_one_line_error(case, work, capsys):
    (work / "junk.npz").write_bytes(b"PK\x03\x04 not really a zip")
    rc, out, err = in_process(_argv(OWN_ERRORS[case], work), capsys)
    assert_clean_error(rc, err)
    assert err.startswith("haptic-click ")


@pytest.mark.parametrize("case", list(PARSER_ERRORS))
def test_bad_arguments_exit_2_without_traceback(case, work, capsys):
    rc, out, err = in_process(_argv(PARSER_ERRORS[case], work), capsys)
    assert_clean_error(rc, err, one_line=False)
    assert out == ""


@pytest.mark.parametrize("case", ["negative_success", "unknown_knob"])
def test_parser_errors_are_one_line(case, work, capsys):
    rc, _, err = in_process(_argv(PARSER_ERRORS[case], work), capsys)
    assert_clean_error(rc, err, one_line=True)


# -- train / evaluate / qlearn ---------------------------------------------------------------------


def test_train_writes_a_run(run_dir):
    from haptic_click.models import LSTMPredictor
    from haptic_click.learn.train import load_checkpoint

    run, proc = run_dir
    assert {"model.pt", "run.json", "history.json"} <= {p.name for p in run.iterdir()}
    info = json.loads((run / "run.json").read_text())
    assert info["model"] == "lstm" and info["elbo"]["epochs"] == 1
    assert isinstance(load_checkpoint(run / "model.pt"), LSTMPredictor)
    history = json.loads((run / "history.json").read_text())
    assert history
    assert "trained lstm" in proc.stdout


def test_train_refuses_to_overwrite(run_dir, dataset, capsys):
    run = run_dir[0]
    before = (run / "model.pt").read_bytes()
    rc, _, err = in_process(
        ["train", "--model", "lstm", "--epochs", 1, "--data", dataset[0], "--out", run, "--quiet"], capsys
    )
    assert_clean_error(rc, err)
    assert (run / "model.pt").read_bytes() == before


def test_evaluate_prediction_prints_json_for_1_5_10(run_dir, dataset):
    from haptic_click.evaluate import prediction_error
    from haptic_click.learn.train import load_checkpoint

    run = run_dir[0]
    proc = run_cli("evaluate", "prediction", "--run", run)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert set(res) == set(HORIZONS)
    for v in res.values():
        assert len(v) == 2 and math.isfinite(v[0]) and v[0] >= 0 and v[1] >= 0
    # the same numbers as the library on the run's held-out split
    info = json.loads((run / "run.json").read_text())
    _, val = HapticDataset.load(dataset[0]).split(info["val_fraction"], seed=info["seed"])
    expect = prediction_error(load_checkpoint(run / "model.pt"), val)
    for h, (m, s) in expect.items():
        assert res[str(h)] == pytest.approx([m, s], rel=1e-6)


def test_qlearn_writes_a_q_network(q_run, capsys):
    from haptic_click.learn.qlearn import load_q
    from haptic_click.learn.train import load_checkpoint

    run, proc = q_run
    q = load_q(run / "q.pt")
    assert q.feature_dim == load_checkpoint(run / "model.pt").feature_dim
    assert "Q-network written" in proc.stdout
    before = (run / "q.pt").read_bytes()
    rc, _, err = in_process(["qlearn", "--run", run, "--iterations", 1, "--quiet"], capsys)
    assert_clean_error(rc, err)
    assert "--force" in err and (run / "q.pt").read_bytes() == before


def test_evaluate_closed_loop(q_run):
    run = q_run[0]
    proc = run_cli("evaluate", "closed-loop", "--run", run, "--episodes", 5)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert set(res) >= {"rate", "ci95", "episodes", "failures", "timing"}
    assert res["episodes"] == 5
    lo, hi = res["ci95"]
    assert 0 <= lo <= res["rate"] <= hi <= 1
    assert sum(res["failures"].values()) == round(5 * (1 - res["rate"]))
    assert set(res["timing"]) == {"mean_s", "std_s", "n"}


def test_qlearn_trains_reproduces_q_settings_by_default(q_run):
    from haptic_click.reproduce import ReproduceConfig

    q = json.loads((q_run[0] / "run.json").read_text())["q"]
    want = ReproduceConfig().q
    assert (q["gamma"], q["ensemble"], q["deviation_done"]) == (want.gamma, want.ensemble, want.deviation_done)
    assert (q["explore_from"], q["explore_margin"]) == (want.explore_from, want.explore_margin)
    assert q["iterations"] == 2 and q["explore"] is True
    assert isinstance(q["hold_steps"], int) and q["hold_steps"] >= 0


def test_qlearn_paper_is_algorithm_1_as_written(run_dir, tmp_path, capsys):
    from haptic_click.learn.qlearn import QConfig

    run = _copy_run(run_dir[0], tmp_path / "paper")
    rc, _, err = in_process(["qlearn", "--run", run, "--iterations", 1, "--paper", "--quiet"], capsys)
    assert rc == 0, err
    q = json.loads((run / "run.json").read_text())["q"]
    paper = QConfig()
    assert (q["gamma"], q["ensemble"], q["deviation_done"]) == (paper.gamma, 1, False)
    assert (q["explore_from"], q["explore_margin"]) == ("success", 0)
    assert q["hold_steps"] is None


@pytest.mark.parametrize("hold", [-1, 2.5, "8", True])
def test_evaluate_closed_loop_with_a_bad_hold_is_a_one_line_error(q_run, tmp_path, capsys, hold):
    run = _copy_run(q_run[0], tmp_path / "hold", with_q=True)
    info = json.loads((run / "run.json").read_text())
    info["q"]["hold_steps"] = hold
    (run / "run.json").write_text(json.dumps(info))
    rc, _, err = in_process(["evaluate", "closed-loop", "--run", run, "--episodes", 2], capsys)
    assert_clean_error(rc, err)
    assert "hold_steps" in err


def _copy_run(src, dst, with_q=False):
    dst.mkdir()
    for name in ("model.pt", "history.json", "run.json") + (("q.pt",) if with_q else ()):
        shutil.copy(src / name, dst / name)
    return dst


def test_evaluate_closed_loop_without_q_is_a_one_line_error(run_dir, tmp_path, capsys):
    run = _copy_run(run_dir[0], tmp_path / "noq")
    rc, _, err = in_process(["evaluate", "closed-loop", "--run", run, "--episodes", 2], capsys)
    assert_clean_error(rc, err)
    assert "qlearn" in err


@pytest.mark.parametrize("what", ["prediction", "closed-loop"])
def test_folder_that_is_not_a_run(tmp_path, capsys, what):
    (tmp_path / "stuff.txt").write_text("hello")
    for cmd in (
        ["evaluate", what, "--run", tmp_path],
        ["qlearn", "--run", tmp_path],
        ["evaluate", what, "--run", tmp_path / "missing"],
    ):
        rc, _, err = in_process(cmd, capsys)
        assert_clean_error(rc, err)
        assert "not a training run" in err


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty", "foreign"])
def test_run_with_a_corrupted_model_is_a_one_line_error(run_dir, tmp_path, capsys, damage):
    run = _copy_run(run_dir[0], tmp_path / "bad")
    blob = (run / "model.pt").read_bytes()
    if damage == "truncated":
        (run / "model.pt").write_bytes(blob[: len(blob) // 3])
    elif damage == "garbage":
        (run / "model.pt").write_bytes(np.random.default_rng(0).bytes(2048))
    elif damage == "empty":
        (run / "model.pt").write_bytes(b"")
    else:
        torch.save({"state_dict": {}}, run / "model.pt")
    for cmd in (["evaluate", "prediction", "--run", run], ["qlearn", "--run", run, "--iterations", 1]):
        rc, _, err = in_process(cmd, capsys)
        assert_clean_error(rc, err)
        assert "model.pt" in err


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_run_with_a_corrupted_q_is_a_one_line_error(q_run, tmp_path, capsys, damage):
    run = _copy_run(q_run[0], tmp_path / "badq", with_q=True)
    blob = (run / "q.pt").read_bytes()
    (run / "q.pt").write_bytes(blob[: len(blob) // 2] if damage == "truncated" else bytes(range(256)) * 4)
    rc, _, err = in_process(["evaluate", "closed-loop", "--run", run, "--episodes", 2], capsys)
    assert_clean_error(rc, err)
    assert "q.pt" in err


def test_run_trained_with_a_relative_data_path_works_from_elsewhere(dataset, tmp_path, monkeypatch, capsys):
    shutil.copy(dataset[0], tmp_path / "d.npz")
    monkeypatch.chdir(tmp_path)
    rc, _, err = in_process(
        ["train", "--model", "lstm", "--epochs", 1, "--data", "d.npz", "--out", "run", "--quiet"], capsys
    )
    assert rc == 0, err
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    rc, out, err = in_process(["evaluate", "prediction", "--run", tmp_path / "run"], capsys)
    assert rc == 0, err


# -- reproduce -------------------------------------------------------------------------------------


def check_results_schema(res: dict, knobs) -> None:
    """The results.json schema: prediction, success, timing, config, versions, wall_time_s."""
    for key in ("prediction", "success", "timing", "config", "versions", "wall_time_s"):
        assert key in res, f"results.json lacks {key!r}"
    for key in ("prediction", "success", "timing"):
        assert set(res[key]) == set(knobs), (key, sorted(res[key]))
    for knob in knobs:
        pred = res["prediction"][knob]
        assert set(PRED_MODELS) <= set(pred), sorted(pred)
        for model in PRED_MODELS:
            assert set(pred[model]) == set(HORIZONS), (knob, model, sorted(pred[model]))
            for h in HORIZONS:
                v = pred[model][h]
                assert isinstance(v, list) and len(v) == 2, (knob, model, h, v)
                mean, std = v
                assert all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
                assert math.isfinite(mean) and mean >= 0 and math.isfinite(std) and std >= 0
        succ = res["success"][knob]
        assert set(ROWS) <= set(succ), sorted(succ)
        for row in ROWS:
            s = succ[row]
            assert {"rate", "ci95", "episodes"} <= set(s), (knob, row, sorted(s))
            n, rate = s["episodes"], s["rate"]
            assert isinstance(n, int) and n >= 1
            k = round(rate * n)
            assert math.isclose(k, rate * n, abs_tol=1e-9), "rate is not successes / episodes"
            lo, hi = s["ci95"]
            assert 0.0 <= lo <= rate <= hi <= 1.0
            assert (lo, hi) == pytest.approx(wilson_interval(k, n))
        t = res["timing"][knob]
        assert set(t) >= {"mean_s", "std_s", "n"}
        assert isinstance(t["n"], int) and t["n"] >= 0
        assert t["n"] == round(succ["ours"]["rate"] * succ["ours"]["episodes"]), "timing is ours' successes"
        if t["n"] == 0:
            assert t["mean_s"] is None and t["std_s"] is None
        else:
            assert math.isfinite(t["mean_s"]) and t["std_s"] >= 0
    assert isinstance(res["config"], dict) and res["config"]
    versions = res["versions"]
    assert isinstance(versions, dict) and {"haptic_click", "python", "numpy", "torch"} <= set(versions)
    assert all(isinstance(v, str) and v for v in versions.values())
    assert isinstance(res["wall_time_s"], float) and res["wall_time_s"] > 0
    cpu = res["task_cpu_s"]  # "knob/seed/kind[/name]" -> CPU seconds of every task
    kinds = {k.split("/")[2] for k in cpu}
    assert {"data", "train", "q", "blind"} == kinds, sorted(cpu)
    assert {k.split("/")[0] for k in cpu} == set(knobs)
    assert all(isinstance(v, (int, float)) and v >= 0 for v in cpu.values()), cpu


def test_schema_check_rejects_broken_results():
    good = {
        "prediction": {"fan": {m: {h: [1.0, 0.1] for h in HORIZONS} for m in PRED_MODELS}},
        "success": {"fan": {r: {"rate": 0.5, "ci95": list(wilson_interval(1, 2)), "episodes": 2} for r in ROWS}},
        "timing": {"fan": {"mean_s": 0.1, "std_s": 0.0, "n": 1}},
        "config": {"seeds": [0]},
        "versions": {"haptic_click": "0", "python": "3", "numpy": "1", "torch": "2"},
        "wall_time_s": 1.0,
        "task_cpu_s": {"fan/0/data": 0.1, "fan/0/train/ours": 2.0, "fan/0/q/ours": 1.0, "fan/0/blind": 0.2},
    }
    check_results_schema(good, ["fan"])
    for breakage in (
        lambda r: r.pop("versions"),
        lambda r: r["prediction"]["fan"]["lstm"].pop("5"),
        lambda r: r["success"]["fan"].pop("threshold"),
        lambda r: r["success"]["fan"]["ours"].update(rate=0.9),
        lambda r: r["timing"]["fan"].update(n=2),
        lambda r: r["task_cpu_s"].pop("fan/0/q/ours"),
        lambda r: r["task_cpu_s"].update({"fan/0/train/ours": -1.0}),
    ):
        broken = json.loads(json.dumps(good))
        breakage(broken)
        with pytest.raises(AssertionError):
            check_results_schema(broken, ["fan"])


def test_reproduce_quick_writes_results_and_tables_and_refuses_to_overwrite(reproduce_job, capsys):
    job, out = reproduce_job
    rc, stdout, stderr = job.wait()
    assert rc == 0, stderr[-3000:]
    res = json.loads((out / "results.json").read_text())
    check_results_schema(res, ["stirrer"])
    cfg = res["config"]
    assert cfg["quick"] is True and cfg["knobs"] == ["stirrer"] and cfg["episodes"] == 5
    assert cfg["elbo"]["epochs"] == 1 and cfg["q"]["iterations"] == 2 and cfg["seeds"] == [0]
    assert all(res["success"]["stirrer"][row]["episodes"] == 5 for row in ROWS)
    assert res["success"]["stirrer"]["oracle"]["k"][0] in (0, 1, 2, 3)
    assert set(res["probe"]["stirrer"]) == {"ours", "ours_paper", "lstm", "non_recurrent", "last_frame"}
    assert all(0.0 <= v <= 1.0 for v in res["probe"]["stirrer"].values())
    assert set(res["seeds"]) == {"0"} and res["seeds"]["0"]["stirrer"]["success"]["ours"]["episodes"] == 5
    tables = (out / "tables.md").read_text()
    assert "Table I" in tables and "Table II" in tables and "probe" in tables
    assert all(f"| {row} |" in tables for row in ROWS)
    assert tables.strip() in stdout
    folder = out / "seed_0" / "stirrer"
    for name in ("ours", "ours_paper", "lstm", "non_recurrent"):
        assert (folder / f"{name}.pt").is_file()
    for row in ("ours", "ours_paper", "ours_no_explore", "lstm", "non_recurrent"):
        assert (folder / f"q_{row}.pt").is_file()
    policies = json.loads((folder / "policies.json").read_text())
    assert policies["ours_paper"]["hold_steps"] is None and isinstance(policies["ours"]["hold_steps"], int)
    assert not list(out.rglob("*.tmp"))
    # a second run refuses to overwrite results.json without --force (one test: one reproduce per xdist worker)
    before = (out / "results.json").read_bytes()
    rc, _, err = in_process(["reproduce", "--quick", "--knobs", "stirrer", "--out", out, "--quiet"], capsys)
    assert_clean_error(rc, err)
    assert "results.json" in err and "--force" in err
    assert (out / "results.json").read_bytes() == before


def test_view_serves_a_reproduce_folder(tmp_path, monkeypatch, capsys):
    """`view --run DIR` reads DIR/seed_<s>/<knob>/policies.json and its checkpoints (as `reproduce` writes them)."""
    pytest.importorskip("viser")
    from haptic_click.models import HapticPOMDP
    from haptic_click.learn.qlearn import QNetwork, save_q
    from haptic_click.learn.train import save_checkpoint
    from haptic_click.widgets import viewer

    model = HapticPOMDP(44, 3, latent_dim=4, hidden_dim=16, action_hidden_dim=4)
    folder = tmp_path / "seed_0" / "stirrer"
    save_checkpoint(model, folder / "ours.pt")
    save_q(QNetwork(model.feature_dim, 3, 8), folder / "q_ours.pt")
    (folder / "policies.json").write_text(json.dumps({"ours": {"model": "ours.pt", "q": "q_ours.pt", "hold_steps": 5}}))
    calls = []
    monkeypatch.setattr(
        viewer, "serve", lambda episodes, port=None, block=True, **kw: calls.append((episodes, port, block))
    )
    rc, _, err = in_process(["view", "--knob", "stirrer", "--run", tmp_path, "--episode", 2], capsys)
    assert rc == 0, err
    ((episodes, port, block),) = calls
    assert port is None and block is True and len(episodes) >= 1
    assert all(ep.get("q_values") is not None for ep in episodes)
    rc, _, err = in_process(["view", "--knob", "stirrer", "--run", tmp_path / "missing"], capsys)
    assert_clean_error(rc, err)
    rc, _, err = in_process(["view", "--knob", "fan", "--run", tmp_path], capsys)  # no fan/ in the folder
    assert_clean_error(rc, err)


def test_console_script_is_the_cli_main():
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "import importlib.metadata as m; "
            "print([e.value for e in m.entry_points(group='console_scripts') "
            "if e.name == 'haptic-click'])",
        ],
        capture_output=True,
        text=True,
        env=ENV,
    )
    assert proc.stdout.strip() == "['haptic_click.cli:main']"


# -- your own recordings: import, train --val / --normalise, the manifest (issue #15) -------------


@pytest.fixture(scope="module")
def imported(work):
    from test_recordings import robot_log

    robot_log(work / "log", n=8, T=16, repeat=4)
    return work / "log"


def test_import_then_train_normalised_with_val_and_group_split(imported, work, capsys):
    from haptic_click.reproduce import ReproduceConfig
    from haptic_click.store.runs import read_manifest

    out = work / "rec.npz"
    rc, stdout, err = in_process(
        [
            "import",
            imported,
            "--out",
            out,
            "--obs",
            "txl*",
            "--actions",
            "qd0,qd1",
            "--success",
            "ok",
            "--fields",
            "dropped",
            "--dedupe",
        ],
        capsys,
    )
    assert rc == 0, err
    summary = json.loads(stdout)
    assert summary["actions"] == "continuous" and summary["n_actions"] == 2 and summary["min_length"] == 16
    assert "raw counts" in summary["scale"]
    rc, _, err = in_process(["import", imported, "--out", out, "--obs", "txl*", "--actions", "qd*"], capsys)
    assert_clean_error(rc, err)  # never over a file without --force
    rc, _, err = in_process(["train", "--data", out, "--out", work / "raw", "--epochs", 1, "--quiet"], capsys)
    assert_clean_error(rc, err)
    assert "field 'obs': 99th percentile" in err and "--normalise" in err
    run = work / "rec_run"
    rc, _, err = in_process(
        [
            "train",
            "--data",
            out,
            "--out",
            run,
            "--epochs",
            1,
            "--quiet",
            "--normalise",
            "grasp",
            "--split-by",
            "recording",
            "--hidden-dim",
            16,
            "--latent-dim",
            4,
            "--batch-size",
            4,
            "--patience",
            3,
        ],
        capsys,
    )
    assert rc == 0, err
    info = read_manifest(run)
    assert info["normalise"] == "grasp" and "normaliser" in info["files"] and info["split_by"] == "recording"
    assert info["actions"] == "continuous" and info["config"]["continuous_actions"] is True
    ours = ReproduceConfig(latent_dim=4, hidden_dim=16)
    want = ours.ours_model(5, 2, 0, continuous_actions=True).config
    assert info["config"] == want and info["elbo"]["reward_weight"] == ours.ours_reward_weight
    assert info["elbo"]["free_nats"] == ours.ours_free_nats and info["elbo"]["batch_size"] == 4
    rc, stdout, err = in_process(["evaluate", "prediction", "--run", run], capsys)
    assert rc == 0 and set(json.loads(stdout)) == {"1", "5", "10"}, err
    rc, _, err = in_process(["qlearn", "--run", run, "--iterations", 2, "--quiet"], capsys)
    assert_clean_error(rc, err)
    assert "Q-learning chooses among discrete phases" in err
    (run / "normaliser.json").write_text((run / "normaliser.json").read_text().replace("1", "2", 1))
    rc, _, err = in_process(["evaluate", "prediction", "--run", run], capsys)
    assert_clean_error(rc, err)
    assert "normaliser.json does not match" in err


def test_train_with_val_data_records_it_and_checks_its_digest(dataset, work, capsys):
    from haptic_click.store.runs import read_manifest

    val = work / "val.npz"
    HapticDataset.load(dataset[0]).subset([0, 1, 2]).save(val)
    run = work / "val_run"
    rc, _, err = in_process(
        [
            "train",
            "--model",
            "lstm",
            "--data",
            dataset[0],
            "--val",
            val,
            "--out",
            run,
            "--epochs",
            1,
            "--hidden-dim",
            8,
            "--quiet",
        ],
        capsys,
    )
    assert rc == 0, err
    info = read_manifest(run)
    assert info["val_fraction"] == 0 and info["val_data"]["path"] == str(val.resolve())
    assert "normaliser" not in info["files"] and info["config"]["hidden_dim"] == 8
    history = json.loads((run / "history.json").read_text())
    assert len(history["val"]["loss"]) == 1
    HapticDataset.load(dataset[0]).subset([3, 4]).save(val, overwrite=True)
    rc, _, err = in_process(["evaluate", "prediction", "--run", run], capsys)
    assert_clean_error(rc, err)
    assert "val.npz changed since the run" in err
    rc, _, err = in_process(
        [
            "train",
            "--model",
            "lstm",
            "--data",
            dataset[0],
            "--val-fraction",
            0,
            "--out",
            work / "noval",
            "--epochs",
            1,
            "--hidden-dim",
            8,
            "--quiet",
        ],
        capsys,
    )
    assert rc == 0, err
    rc, _, err = in_process(["evaluate", "prediction", "--run", work / "noval"], capsys)
    assert_clean_error(rc, err)
    assert "no held-out data" in err


def test_stale_normaliser_beside_a_run_is_refused(run_dir, tmp_path, capsys):
    run = tmp_path / "copy"
    shutil.copytree(run_dir[0], run)
    (run / "normaliser.json").write_text("{}")
    rc, _, err = in_process(["evaluate", "prediction", "--run", run], capsys)
    assert_clean_error(rc, err)
    assert "normaliser.json is not part of the run" in err


@pytest.fixture
def reproduce_configs(monkeypatch):
    """The configs `reproduce` is called with, in order (it only writes a stub tables.md)."""
    import haptic_click.reproduce.run as run

    seen = []

    def fake_reproduce(cfg, out, force=False, progress=True):
        seen.append(cfg)
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "tables.md").write_text("tables\n")
        return {"wall_time_s": 0.0}

    monkeypatch.setattr(run, "reproduce", fake_reproduce)
    return seen


def test_reproduce_data_episodes_sets_the_data_size(tmp_path, reproduce_configs, capsys):
    """``--data-episodes N`` hands `reproduce` the preset of ``data_episodes=N``: the epochs follow, so
    the gradient steps stay the quick preset's 20 epochs (ours 8) over 200 + 200; nothing else changes."""
    from haptic_click.reproduce import ReproduceConfig

    rc, _, err = in_process(["reproduce", "--quick", "--out", tmp_path / "r", "--data-episodes", 400], capsys)
    assert rc == 0, err
    (got,) = reproduce_configs
    assert got == ReproduceConfig.preset(True, data_episodes=400)
    assert (got.data_episodes, got.elbo.epochs, got.ours_epochs) == (400, 10, 4)
    base = ReproduceConfig.preset(True)
    assert got == dataclasses.replace(
        base, data_episodes=400, elbo=dataclasses.replace(base.elbo, epochs=10), ours_epochs=4
    )


def test_reproduce_workers_sets_the_processes(tmp_path, reproduce_configs, capsys):
    """``--workers N`` hands `reproduce` the preset with ``workers=N`` and nothing else changed."""
    from haptic_click.reproduce import ReproduceConfig

    rc, _, err = in_process(["reproduce", "--quick", "--out", tmp_path / "r", "--workers", 2], capsys)
    assert rc == 0, err
    assert reproduce_configs == [ReproduceConfig.preset(True, workers=2)]


def test_reproduce_epochs_sets_every_representations_epochs(tmp_path, reproduce_configs, capsys):
    """``--epochs N`` hands `reproduce` the preset with every representation's epochs, ours' own too, at N."""
    from haptic_click.reproduce import ReproduceConfig

    rc, _, err = in_process(["reproduce", "--quick", "--out", tmp_path / "r", "--epochs", 3], capsys)
    assert rc == 0, err
    (got,) = reproduce_configs
    base = ReproduceConfig.preset(True)
    assert got == dataclasses.replace(base, elbo=dataclasses.replace(base.elbo, epochs=3), ours_epochs=3)
    assert got.ours_elbo(0).epochs == 3
    # the default ours is the predictor: a 10-step L2 frame loss from 8 starts, the cosine step,
    # a decoder that reads the last frame and starts at "no change"
    elbo = got.ours_elbo(0, "speaker")
    assert (elbo.overshooting, elbo.overshooting_target, elbo.overshooting_loss, elbo.overshooting_starts) == (
        10,
        "frame",
        "l2",
        8,
    )
    assert elbo.lr_schedule == "cosine" == got.elbo.lr_schedule
    config = got.ours_model(44, 3, 0).config
    assert config["decoder_reads_frame"] and config["persistence_init"]
