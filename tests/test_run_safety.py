"""Runs you can trust: every fault a careless or hostile user meets, reproduced for real.

Process faults (kills, Ctrl-C, SIGTERM, two writers, busy ports, a full or
read-only disk) run the installed ``haptic-click`` script as subprocesses;
file faults (a stale or foreign ``q.pt``, a replaced model, a damaged
manifest, a crafted pickle) run through ``cli.main`` in-process. Kill moments
come from a seeded generator, so a failure replays.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from haptic_click import cli
from haptic_click.store.checkpoint import CheckpointError, load_q, save_checkpoint
from haptic_click.data import HapticDataset
from haptic_click.store.fileio import LOCK_NAME
from haptic_click.models import LSTMPredictor
from haptic_click.store.runs import RUN_FILE

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
RNG = np.random.default_rng(12)
TINY_REPRO = (  # the standard data's size (the presets collect four times as many)
    *("reproduce", "--quick", "--episodes", "4", "--epochs", "1", "--q-iterations", "2", "--data-episodes", "200"),
    "--quiet",
)


def exe() -> str:
    path = shutil.which("haptic-click")
    assert path, "the haptic-click console script is not installed"
    return path


def _default_sigint() -> None:
    """In the child before exec: Ctrl-C as a terminal delivers it. A runner started in the
    background (``nohup ... &``) ignores SIGINT, and Python keeps an ignored SIGINT ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(*args, cwd=None) -> subprocess.Popen:
    return subprocess.Popen(
        [exe(), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        cwd=cwd,
        preexec_fn=_default_sigint,
    )


def finish(proc: subprocess.Popen, timeout=300) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def run(*args, cwd=None, timeout=300) -> tuple[int, str, str]:
    return finish(start(*args, cwd=cwd), timeout)


def in_process(argv, capsys) -> tuple[int, str]:
    capsys.readouterr()
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as e:
        rc = e.code
    return rc, capsys.readouterr().err


def one_line_error(rc, err, code=2):
    lines = [x for x in err.splitlines() if x.strip()]
    assert rc == code, (rc, err)
    assert "Traceback" not in err, err
    assert len(lines) == 1, f"expected one line, got:\n{err}"
    return lines[0]


def wait_for(predicate, proc=None, timeout=120.0, what="condition"):
    t0 = time.monotonic()
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"process ended (rc {proc.returncode}) before {what}: {proc.communicate()}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def temps(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.endswith(".tmp") or p.name.startswith(".write-probe")]


# -- shared data and runs (in-process; the faults below use copies) -------------------------------


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("safety")


@pytest.fixture(scope="module")
def data(work):
    """Two tiny datasets written by `simulate`: stirrer and fan."""
    paths = {}
    for knob in ("stirrer", "fan"):
        paths[knob] = work / f"{knob}.npz"
        rc = cli.main(
            [
                "simulate",
                "--knob",
                knob,
                "--success",
                "4",
                "--failure",
                "4",
                "--seed",
                "3",
                "--quiet",
                "--out",
                str(paths[knob]),
            ]
        )
        assert rc == 0
    return paths


@pytest.fixture(scope="module")
def q_run(work, data):
    """A complete stirrer run: lstm, one epoch, with its Q-network."""
    run_dir = work / "run_ours"
    assert (
        cli.main(
            [
                "train",
                "--model",
                "lstm",
                "--epochs",
                "1",
                "--data",
                str(data["stirrer"]),
                "--out",
                str(run_dir),
                "--quiet",
            ]
        )
        == 0
    )
    assert cli.main(["qlearn", "--run", str(run_dir), "--iterations", "2", "--quiet"]) == 0
    return run_dir


def copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(LOCK_NAME))
    return dst


# -- 1-4: a run folder is consistent or refused ----------------------------------------------------


def test_a_stale_q_network_is_refused(q_run, data, tmp_path, capsys):
    stale = copy_run(q_run, tmp_path / "run_stale")
    rc, err = in_process(
        [
            "train",
            "--data",
            data["fan"],
            "--model",
            "lstm",
            "--seed",
            3,
            "--epochs",
            1,
            "--out",
            stale,
            "--force",
            "--quiet",
        ],
        capsys,
    )
    assert rc == 0, err
    assert not (stale / "q.pt").exists()  # retraining removes the old run's Q-network
    shutil.copy(q_run / "q.pt", stale / "q.pt")  # ... and a copied-in one is foreign
    rc, err = in_process(["evaluate", "closed-loop", "--run", stale, "--episodes", 3], capsys)
    line = one_line_error(rc, err)
    assert "q.pt" in line and "stale or foreign" in line
    # redoing the step with --force repairs the run
    rc, err = in_process(["qlearn", "--run", stale, "--iterations", 2, "--quiet", "--force"], capsys)
    assert rc == 0, err
    rc, err = in_process(["evaluate", "closed-loop", "--run", stale, "--episodes", 2], capsys)
    assert rc == 0, err


def test_the_run_takes_its_knob_from_the_data(data, tmp_path, capsys):
    out = tmp_path / "fan_run"
    rc, err = in_process(
        ["train", "--data", data["fan"], "--model", "lstm", "--epochs", 1, "--out", out, "--quiet"], capsys
    )
    assert rc == 0, err
    manifest = json.loads((out / RUN_FILE).read_text())
    assert manifest["knob"] == "fan" and manifest["class"] == "LSTMPredictor"
    assert manifest["data"]["sha256"] and manifest["files"]["model"]["sha256"]
    wrong = tmp_path / "wrong"
    rc, err = in_process(["train", "--data", data["fan"], "--knob", "speaker", "--epochs", 1, "--out", wrong], capsys)
    line = one_line_error(rc, err)
    assert "--knob speaker" in line and "fan" in line
    assert not wrong.exists()  # a failed command leaves no empty run folder


def test_a_model_that_is_not_the_manifests_is_refused(q_run, tmp_path, capsys):
    run_dir = copy_run(q_run, tmp_path / "swapped")
    save_checkpoint(LSTMPredictor(44, 3, hidden_dim=8), run_dir / "model.pt", overwrite=True)
    for what in ("prediction", "closed-loop"):
        rc, err = in_process(["evaluate", what, "--run", run_dir, "--episodes", 2], capsys)
        line = one_line_error(rc, err)
        assert "model.pt" in line and "does not match" in line
    # a manifest edited to name another class, with the digest left right: the class check refuses
    run_dir = copy_run(q_run, tmp_path / "relabelled")
    manifest = json.loads((run_dir / RUN_FILE).read_text())
    manifest.update(model="ours", **{"class": "HapticPOMDP"})
    (run_dir / RUN_FILE).write_text(json.dumps(manifest))
    rc, err = in_process(["evaluate", "prediction", "--run", run_dir], capsys)
    line = one_line_error(rc, err)
    assert "holds a LSTMPredictor, expected a HapticPOMDP" in line


def test_a_run_interrupted_after_its_checkpoint_is_refused(q_run, tmp_path, capsys):
    """What a kill between the new model.pt and the new run.json leaves: the old manifest is gone first."""
    run_dir = copy_run(q_run, tmp_path / "half")
    (run_dir / RUN_FILE).unlink()
    for cmd in (["evaluate", "prediction", "--run", run_dir], ["qlearn", "--run", run_dir, "--force"]):
        rc, err = in_process(cmd, capsys)
        line = one_line_error(rc, err)
        assert "run.json is missing" in line and "incomplete" in line


@pytest.mark.parametrize("content", ["{}", "{not json", "[1, 2]", '{"format": "haptic_click.run"}', "\x00\xff"])
def test_a_damaged_manifest_is_a_one_line_error_naming_it(q_run, tmp_path, capsys, content):
    run_dir = copy_run(q_run, tmp_path / "damaged")
    (run_dir / RUN_FILE).write_bytes(content.encode("latin-1"))
    for cmd in (
        ["evaluate", "prediction", "--run", run_dir],
        ["evaluate", "closed-loop", "--run", run_dir],
        ["qlearn", "--run", run_dir, "--force"],
    ):
        rc, err = in_process(cmd, capsys)
        assert str(run_dir / RUN_FILE) in one_line_error(rc, err)


def test_changed_training_data_is_refused(q_run, data, tmp_path, capsys):
    run_dir = copy_run(q_run, tmp_path / "moved_data")
    manifest = json.loads((run_dir / RUN_FILE).read_text())
    other = tmp_path / "stirrer_copy.npz"
    HapticDataset.load(data["fan"]).save(other)
    manifest["data"]["path"] = str(other)
    (run_dir / RUN_FILE).write_text(json.dumps(manifest))
    rc, err = in_process(["evaluate", "prediction", "--run", run_dir], capsys)
    assert "changed since" in one_line_error(rc, err)


def test_a_crafted_pickle_never_runs(q_run, tmp_path, capsys):
    """A .pt whose unpickling would create a file: refused, and the file is never created."""
    marker = tmp_path / "pwned"

    class Exploit:
        def __reduce__(self):
            return (Path.touch, (marker,))

    for name in ("model.pt", "q.pt"):
        run_dir = copy_run(q_run, tmp_path / f"evil_{name}")
        torch.save({"format": "haptic_click.checkpoint", "payload": Exploit()}, run_dir / name)
        manifest = json.loads((run_dir / RUN_FILE).read_text())  # the attacker also fixes the digest
        from haptic_click.store.fileio import sha256_file

        manifest["files"]["q" if name == "q.pt" else "model"]["sha256"] = sha256_file(run_dir / name)
        (run_dir / RUN_FILE).write_text(json.dumps(manifest))
        rc, err = in_process(["evaluate", "closed-loop", "--run", run_dir, "--episodes", 2], capsys)
        assert name in one_line_error(rc, err)
        with pytest.raises(CheckpointError):
            load_q(run_dir / name)
    assert not marker.exists()


# -- 5: concurrent writers -------------------------------------------------------------------------


def test_a_second_train_into_the_same_folder_fails_at_once(tmp_path):
    out = tmp_path / "shared"
    first = start("train", "--model", "lstm", "--epochs", 2, "--out", out, "--quiet")
    try:
        wait_for(lambda: (out / LOCK_NAME).exists(), first, what="the first writer's lock")
        rc, _, err = run("train", "--model", "lstm", "--epochs", 2, "--out", out, "--force", "--quiet")
        line = one_line_error(rc, err)
        assert "being written by another haptic-click process" in line and f"pid {first.pid}" in line
    finally:
        rc, _, err = finish(first)
    assert rc == 0, err
    assert cli.main(["evaluate", "prediction", "--run", str(out)]) == 0  # the winner's run is whole


def test_reproduce_concurrency_interrupt_and_rerun(tmp_path):
    """Two `reproduce` to one folder: the second fails at once; Ctrl-C of the first (workers running)
    exits 130 in one line with no temp files; running it again completes, with the same success,
    prediction and probe numbers as the same command run in another folder (CLI determinism)."""
    out = tmp_path / "repro"
    args = (*TINY_REPRO, "--knobs", "stirrer", "speaker", "--out", out)
    first = start(*args)
    try:
        wait_for(lambda: (out / LOCK_NAME).exists(), first, what="the lock")
        rc, _, err = run(*args, "--force")
        assert "being written by another" in one_line_error(rc, err)
        wait_for(lambda: any(out.rglob("*.pt")), first, what="the first checkpoint")
        time.sleep(float(RNG.uniform(0.0, 3.0)))
        first.send_signal(signal.SIGINT)
        rc, _, err = finish(first)
    finally:
        if first.poll() is None:
            first.kill()
    assert one_line_error(rc, err, code=130).endswith("interrupted")
    assert not temps(out) and not (out / "results.json").exists()
    # the re-run completes; a second run of the same command elsewhere gives the same numbers
    again = start(*args[:-1], tmp_path / "again")
    rc, _, err = run(*args, "--force")
    assert rc == 0, err
    rc2, _, err2 = finish(again)
    assert rc2 == 0, err2
    a, b = (json.loads((folder / "results.json").read_text()) for folder in (out, tmp_path / "again"))
    assert set(a["success"]) == {"stirrer", "speaker"} and not temps(out)
    for key in ("success", "prediction", "probe"):
        assert json.dumps(a[key], sort_keys=True) == json.dumps(b[key], sort_keys=True), key


# -- 6: ports --------------------------------------------------------------------------------------


@pytest.mark.parametrize("port", ["70000", "0", "-1", "http"])
def test_view_rejects_a_bad_port_at_once(port):
    rc, _, err = run("view", "--knob", "stirrer", "--port", port, timeout=60)
    assert rc == 2 and "Traceback" not in err and "--port" in err


def test_view_on_a_busy_port_is_an_error():
    pytest.importorskip("viser")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        rc, _, err = run("view", "--knob", "stirrer", "--port", port, timeout=120)
    line = one_line_error(rc, err)
    assert f"port {port}" in line and "busy" in line


def test_viewer_constructor_validates_its_port():
    viewer = pytest.importorskip("haptic_click.widgets.viewer")
    for bad in (70000, -1, 1.5, "80", True):
        with pytest.raises(ValueError, match="port must be an integer"):
            viewer.KnobViewer(None, port=bad)


# -- 7: file modes follow the umask ------------------------------------------------------------------


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600)])
def test_every_written_file_follows_the_umask(data, tmp_path, capsys, umask, mode):
    old = os.umask(umask)
    try:
        out = tmp_path / "modes"
        assert (
            in_process(
                ["train", "--data", data["stirrer"], "--model", "lstm", "--epochs", 1, "--out", out, "--quiet"], capsys
            )[0]
            == 0
        )
        assert in_process(["qlearn", "--run", out, "--iterations", 1, "--quiet"], capsys)[0] == 0
        assert (
            in_process(
                ["simulate", "--knob", "fan", "--success", 1, "--failure", 1, "--quiet", "--out", tmp_path / "d.npz"],
                capsys,
            )[0]
            == 0
        )
    finally:
        os.umask(old)
    written = [out / n for n in ("model.pt", "history.json", "q.pt", RUN_FILE)] + [tmp_path / "d.npz"]
    assert {p.name: oct(stat.S_IMODE(p.stat().st_mode)) for p in written} == {p.name: oct(mode) for p in written}


# -- 8 and 9: full and read-only disks (need root to mount a small tmpfs) --------------------------------


@pytest.fixture
def small_mount(tmp_path):
    """A 64 KiB tmpfs (root only), unmounted afterwards; yields a mount function."""
    mounted = []

    def mount(options: str) -> Path:
        point = tmp_path / f"mnt{len(mounted)}"
        point.mkdir()
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)], capture_output=True)
        if proc.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here (needs root): {proc.stderr.decode().strip()}")
        mounted.append(point)
        return point

    yield mount
    for point in mounted:
        subprocess.run(["umount", "-l", str(point)], capture_output=True)


def test_a_full_disk_is_one_clear_line_and_leaves_nothing(data, small_mount):
    disk = small_mount("size=64k")
    rc, out, err = run(
        "train", "--data", data["stirrer"], "--model", "lstm", "--epochs", 1, "--out", disk / "run", "--quiet"
    )
    line = one_line_error(rc, err)
    assert "no space left on device" in line and "model.pt" in line
    assert "trained" not in out
    assert list(disk.iterdir()) == []  # no half file, no temp file, no empty run folder
    rc, _, err = run(
        "simulate", "--knob", "fan", "--success", 20, "--failure", 20, "--quiet", "--out", disk / "big.npz"
    )
    assert "no space left on device" in one_line_error(rc, err)
    assert list(disk.iterdir()) == []


def test_a_read_only_folder_fails_before_any_work(data, small_mount, tmp_path):
    disk = small_mount("size=64k,ro")
    for args in (
        ["train", "--data", data["stirrer"], "--epochs", 1, "--out", disk / "run"],
        ["simulate", "--knob", "fan", "--out", disk / "x.npz"],
        [*TINY_REPRO, "--knobs", "stirrer", "--out", disk / "repro"],
    ):
        rc, out, err = run(*args)
        assert "not writable" in one_line_error(rc, err)
        assert "trained" not in out and "wrote" not in out


# -- 9: kills, Ctrl-C, SIGTERM, leftovers ------------------------------------------------------------


def test_sigkill_during_simulate_leaves_the_output_absent_or_whole(tmp_path):
    out = tmp_path / "killed.npz"
    for delay in RNG.uniform(0.5, 4.0, size=3):
        proc = start(
            "simulate", "--knob", "speaker", "--success", 300, "--failure", 300, "--quiet", "--out", out, "--force"
        )
        time.sleep(float(delay))
        proc.kill()
        proc.communicate()
        if out.exists():
            assert len(HapticDataset.load(out)) == 600
    rc, _, err = run(
        "simulate", "--knob", "speaker", "--success", 2, "--failure", 2, "--quiet", "--out", out, "--force"
    )
    assert rc == 0, err
    assert len(HapticDataset.load(out)) == 4
    assert not temps(tmp_path), temps(tmp_path)  # the re-run removed what the killed writers left


def test_sigkill_during_train_leaves_a_run_that_is_whole_or_refused(data, tmp_path, capsys):
    out = tmp_path / "killed_run"
    for delay in RNG.uniform(1.0, 5.0, size=3):
        proc = start(
            "train", "--data", data["stirrer"], "--model", "lstm", "--epochs", 40, "--out", out, "--force", "--quiet"
        )
        time.sleep(float(delay))
        proc.kill()
        proc.communicate()
        if out.exists():
            rc, err = in_process(["evaluate", "prediction", "--run", out], capsys)
            assert rc == 0 or "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    rc, _, err = run(
        "train", "--data", data["stirrer"], "--model", "lstm", "--epochs", 1, "--out", out, "--force", "--quiet"
    )
    assert rc == 0, err
    assert in_process(["evaluate", "prediction", "--run", out], capsys)[0] == 0
    assert not temps(out)


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_signals_during_train_exit_cleanly(tmp_path, sig, code, word):
    out = tmp_path / "signalled"
    proc = start("train", "--model", "lstm", "--epochs", 50, "--out", out, "--quiet")
    wait_for(lambda: (out / LOCK_NAME).exists(), proc, what="the lock")
    time.sleep(float(RNG.uniform(0.5, 2.5)))
    proc.send_signal(sig)
    rc, _, err = finish(proc)
    assert one_line_error(rc, err, code=code) == f"haptic-click train: {word}"
    assert not out.exists() or not temps(out)


HOLDING = r"""
import os, signal, sys, threading
from haptic_click.cli import app
assert "torch" not in sys.modules
what = sys.argv[1]
if what == "term":
    signal.signal(signal.SIGTERM, app.on_signal)  # as main() sets it
if what == "ignored":
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a runner in the background
sig = signal.SIGTERM if what == "term" else signal.SIGINT
threading.Timer(0.05, os.kill, (os.getpid(), sig)).start()  # while torch loads (a second or more)
try:
    app.import_torch_holding_signals()
    print("imported", "torch" in sys.modules)
except KeyboardInterrupt:
    print("interrupted after the import", "torch" in sys.modules)
except app.Terminated:
    print("terminated after the import", "torch" in sys.modules)
"""


@pytest.mark.parametrize(
    "what, said",
    [("int", "interrupted after the import True"), ("term", "terminated after the import True"),
     ("ignored", "imported True")],
)  # fmt: skip
def test_a_signal_while_torch_loads_acts_once_it_is_in(what, said):
    """Ctrl-C inside torch's import once aborted the process from C++ (``pybind11::error_already_set``,
    exit -6): the signal is now held until the import is done, then acts as it would have."""
    proc = subprocess.run(
        [sys.executable, "-c", HOLDING, what], capture_output=True, text=True, env=ENV, timeout=120,
        preexec_fn=_default_sigint,
    )  # fmt: skip
    assert proc.returncode == 0 and proc.stdout.strip() == said, (proc.returncode, proc.stdout, proc.stderr[-2000:])


INSIDE_IMPORTLIB = r"""
import signal, time, types
from haptic_click.cli import app
signal.signal(signal.SIGINT, app.on_signal)  # as main() sets it
signal.signal(signal.SIGTERM, app.on_signal)
inside = types.SimpleNamespace(f_code=types.SimpleNamespace(co_filename="<frozen importlib._bootstrap>"))
outside = types.SimpleNamespace(f_code=types.SimpleNamespace(co_filename=app.__file__))
for sig, raised in ((signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, app.Terminated)):
    try:
        app.on_signal(sig, outside)
    except raised:
        print("raised at once", sig.name)
    try:
        app.on_signal(sig, inside)  # where a raise would be dropped: sent again instead
        print("held", sig.name)
        time.sleep(10)
    except raised:
        print("raised again", sig.name)
"""


def test_a_signal_inside_importlib_is_sent_again_not_dropped():
    """A Ctrl-C raised inside a module lock's weakref callback was printed as "Exception ignored" and
    dropped (`train` then finished with status 0): inside importlib the handler sends it again."""
    proc = subprocess.run(
        [sys.executable, "-c", INSIDE_IMPORTLIB], capture_output=True, text=True, env=ENV, timeout=120,
        preexec_fn=_default_sigint,
    )  # fmt: skip
    said = [f"{w} {s}" for s in ("SIGINT", "SIGTERM") for w in ("raised at once", "held", "raised again")]
    assert proc.returncode == 0 and proc.stdout.split("\n")[:-1] == said, (proc.stdout, proc.stderr[-2000:])


def test_ctrl_c_while_starting_up_is_one_line(tmp_path):
    """Ctrl-C just after the command started work: while it imports torch and loads the data."""
    for delay in RNG.uniform(0.0, 0.5, size=2):
        out = tmp_path / f"early{delay:.3f}"
        proc = start("train", "--model", "lstm", "--epochs", 50, "--out", out, "--quiet")
        wait_for(lambda out=out: (out / LOCK_NAME).exists(), proc, what="the lock")
        time.sleep(float(delay))
        proc.send_signal(signal.SIGINT)
        rc, _, err = finish(proc)
        assert one_line_error(rc, err, code=130).endswith("interrupted")
        assert not out.exists()  # the folder it had just made is removed again


@pytest.mark.parametrize("steps", [0, -5, 1.5, "10"])
def test_env_rejects_a_bad_episode_length(steps):
    from haptic_click.sim import KnobEnv

    with pytest.raises(ValueError, match="max_steps"):
        KnobEnv("stirrer", max_steps=steps)


@pytest.mark.parametrize(
    "build",
    [
        "HapticPOMDP(44, 3, latent_dim=-1)",
        "HapticPOMDP(0, 3)",
        "HapticPOMDP(44, 3, hidden_dim=2.5)",
        "NonRecurrent(44, 3, latent_dim=0)",
        "NonRecurrent(44, 3, window=0)",
        "LSTMPredictor(44, 3, hidden_dim=0)",
        "LSTMPredictor(44, True)",
        "ChancePredictor(0, 3)",
        "ChancePredictor(44, 3, n_frames=-1)",
        "LastFramePredictor(-44, 3)",
        "QNetwork(-1)",
        "QNetwork(4, hidden=0)",
    ],
)
def test_model_constructors_name_the_bad_argument(build):
    from haptic_click import models
    from haptic_click.learn.qlearn import QNetwork

    namespace = {**vars(models), "QNetwork": QNetwork}
    name = build.split("(")[0]
    with pytest.raises(ValueError, match=rf"^{name}: \w+ must be a (positive|non-negative) integer, got"):
        eval(build, namespace)


@pytest.mark.parametrize(
    "signal_error, code, word", [(KeyboardInterrupt, 130, "interrupted"), (None, 143, "terminated")]
)
def test_a_signal_wrapped_by_python_is_still_a_signal(monkeypatch, capsys, tmp_path, signal_error, code, word):
    """Ctrl-C while Python builds a class (torch's lazy imports) surfaces as a RuntimeError caused by it."""
    from haptic_click.cli import app

    signal_error = signal_error or app.Terminated

    def command(args):
        try:
            raise signal_error()
        except BaseException as e:
            raise RuntimeError("Error calling __set_name__ on 'cached_property' instance") from e

    monkeypatch.setitem(app.COMMANDS, "simulate", command)
    rc, err = in_process(["simulate", "--out", tmp_path / "x.npz"], capsys)
    assert one_line_error(rc, err, code=code) == f"haptic-click simulate: {word}"
    # a plain RuntimeError stays an error
    monkeypatch.setitem(app.COMMANDS, "simulate", lambda args: (_ for _ in ()).throw(RuntimeError("boom")))
    rc, err = in_process(["simulate", "--out", tmp_path / "x.npz"], capsys)
    assert one_line_error(rc, err) == "haptic-click simulate: error: boom"
