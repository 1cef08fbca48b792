"""The `haptic-click` command: simulate, import, train, evaluate, qlearn, reproduce, view.

Every subcommand validates its arguments and prints a one-line error (no
traceback) with a non-zero exit status on bad input. Outputs are never
overwritten without `--force`.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..store.fileio import atomic_write_text
from ..sim import KNOBS

KNOB_NAMES = tuple(KNOBS)


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _parsed(text: str, cast: type, what: str):
    """argparse helper: ``cast(text)`` or a one-line error saying what was expected."""
    try:
        return cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None


def _nonneg_int(text: str) -> int:
    v = _parsed(text, int, "a non-negative integer")
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {v}")
    return v


def _pos_int(text: str) -> int:
    v = _nonneg_int(text)
    if v == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return v


def _nonneg_float(text: str) -> float:
    v = _parsed(text, float, "a number >= 0")
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return v


def _pos_float(text: str) -> float:
    v = _nonneg_float(text)
    if v == 0:
        raise argparse.ArgumentTypeError("expected a number > 0, got 0")
    return v


def _fraction(text: str) -> float:
    v = _nonneg_float(text)
    if v >= 1:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1), got {v}")
    return v


def cmd_simulate(args) -> None:
    """Collect a dataset with the chance controller and print its summary."""
    from ..data.standard import build_standard

    if args.standard:
        out = Path(args.out)
        if out.exists() and any(out.iterdir()) and not args.force:
            raise CLIError(f"{out} exists and is not empty; pass --force to overwrite")
        from ..evaluate.calibration import calibrate_standard
        from ..store.fileio import output_folder

        with output_folder(out):
            manifest = build_standard(args.standard, out, overwrite=args.force, progress=not args.quiet,
                                      calibrate=calibrate_standard)
        print(json.dumps(manifest, indent=2))
        return
    from ..data.collection import collect

    if args.knob is None:
        raise CLIError("--knob is required (or --standard NAME)")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise CLIError(f"--out must end in .npz, got {out}")
    if out.exists() and not args.force:
        raise CLIError(f"{out} exists; pass --force to overwrite")
    if not out.parent.exists():
        raise CLIError(f"folder {out.parent} does not exist")
    from ..store.fileio import check_writable

    check_writable(out.parent)  # before the work, not after it
    ds = collect(args.knob, args.success, args.failure, seed=args.seed, progress=not args.quiet)
    ds.meta["command"] = " ".join(["haptic-click", *args.argv])
    ds.save(out, overwrite=args.force)
    summary = ds.summary()
    summary["path"] = str(out)
    print(json.dumps(summary, indent=2, default=str))


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block), exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _train_data(args):
    """The training data, its record for the manifest, and its knob (from the data when it says)."""
    from ..data.dataset import HapticDataset
    from ..store.runs import data_record
    from ..data.standard import load_standard

    if not args.data:
        knob = args.knob or "stirrer"
        return load_standard("knobs-v2", knob), data_record(None, knob), knob
    data = HapticDataset.load(args.data)
    knob = data.meta.get("knob")
    if args.knob and knob and args.knob != knob:
        raise CLIError(f"--knob {args.knob}, but {args.data} holds {knob} episodes (its meta.knob)")
    return data, data_record(args.data, knob or args.knob), knob or args.knob


def _splits(args, data):
    """``(train, val, manifest fields)``: ``--val`` data, a (group-aware) split, or no held-out data."""
    from ..data.dataset import HapticDataset
    from ..store.runs import data_record

    if args.val:
        if args.split_by:
            raise CLIError("--split-by splits --data; with --val there is no split")
        val = HapticDataset.load(args.val)
        return data, val, {"val_fraction": 0.0, "val_data": data_record(args.val, None), "split_by": None}
    fraction = 0.2 if args.val_fraction is None else args.val_fraction
    if fraction == 0:
        return data, None, {"val_fraction": 0.0, "split_by": None}
    train, val = data.split(fraction, seed=args.seed, by=args.split_by)
    return train, val, {"val_fraction": fraction, "split_by": args.split_by}


def _model_and_elbo(args, data):
    """The model and its training, from the `reproduce` configuration (``ours`` as in the README)."""
    import dataclasses

    from ..reproduce.pipeline import ReproduceConfig, build_models

    from ..learn.train import ELBOConfig

    base = ReproduceConfig()
    elbo = ELBOConfig(epochs=args.epochs, optimizer=args.optimizer, lr=args.lr)  # patience 20 unless given
    for flag, key in (("batch_size", "batch_size"), ("patience", "patience"), ("free_nats", "free_nats")):
        if getattr(args, flag) is not None:
            elbo = dataclasses.replace(elbo, **{key: getattr(args, flag)})
    sizes = {k: getattr(args, k) for k in ("latent_dim", "hidden_dim") if getattr(args, k) is not None}
    cfg = dataclasses.replace(base, elbo=elbo, **sizes,
                              **({"ours_free_nats": args.free_nats} if args.free_nats is not None else {}))
    model = build_models(cfg, data.obs_dim, data.n_actions, args.seed, data.continuous_actions)[args.model]
    return model, cfg.ours_elbo(args.seed) if args.model == "ours" else dataclasses.replace(elbo, seed=args.seed)


def cmd_train(args) -> None:
    """Train one representation; writes RUN/model.pt, history.json, normaliser.json and, last, run.json."""
    import dataclasses

    from ..store.fileio import output_folder
    from ..store.runs import FILES, RUN_FILE, invalidate, write_manifest

    out = Path(args.out)
    with output_folder(out):  # writable and ours before any work
        if not args.force:
            for name in (RUN_FILE, *FILES.values()):
                if (out / name).exists():
                    raise CLIError(f"{out / name} exists; pass --force to overwrite the run")
        from ..store.checkpoint import save_checkpoint
        from ..data.normalise import NORMALISERS, check_scale
        from ..learn.train import train_elbo

        data, record, knob = _train_data(args)
        train, val, split = _splits(args, data)
        norm = NORMALISERS[args.normalise]().fit(train) if args.normalise != "none" else None
        if norm is not None:
            train, val = norm(train), (None if val is None else norm(val))
        for part, name in ((train, args.data or "knobs-v2"), (val, args.val)):
            problem = None if part is None else check_scale(part)
            if problem:
                raise CLIError(f"{name}: {problem}")
        model, cfg = _model_and_elbo(args, data)
        hist = train_elbo(model, train, val, cfg, progress=not args.quiet)
        invalidate(out)
        save_checkpoint(model, out / FILES["model"], overwrite=True)
        atomic_write_text(out / FILES["history"], json.dumps(hist, indent=1, default=float))
        roles = ("model", "history")
        if norm is not None:
            norm.save(out / FILES["normaliser"], overwrite=True)
            roles += ("normaliser",)
        write_manifest(out, {"model": args.model, "class": type(model).__name__, "knob": knob, "data": record,
                             "seed": args.seed, "elbo": dataclasses.asdict(cfg), **split,
                             "normalise": None if norm is None else norm.kind, "actions": data.action_kind,
                             "n_actions": data.n_actions, "config": model.config}, roles=roles)
    print(f"trained {args.model} on {len(train)} sequences; checkpoint {out / FILES['model']}")


def cmd_import(args) -> None:
    """Import CSV recordings into a HapticDataset .npz and print its summary."""
    from ..store.fileio import check_writable
    from ..data.normalise import check_scale
    from ..data.recordings import load_recordings

    out = Path(args.out)
    if out.suffix != ".npz":
        raise CLIError(f"--out must end in .npz, got {out}")
    if out.exists() and not args.force:
        raise CLIError(f"{out} exists; pass --force to overwrite")
    if not out.parent.exists():
        raise CLIError(f"folder {out.parent} does not exist")
    check_writable(out.parent)
    ds = load_recordings(args.path, args.obs, args.actions, rewards=args.rewards, success=args.success,
                         fields=args.fields or (), time=args.time, rate=args.rate, dedupe=args.dedupe,
                         max_trim=args.max_trim, discrete_actions=args.discrete_actions, n_actions=args.n_actions,
                         meta={"command": " ".join(["haptic-click", *args.argv])})
    ds.save(out, overwrite=args.force)
    summary = {**ds.summary(), "path": str(out), "scale": check_scale(ds) or "ok"}
    summary.pop("meta")
    print(json.dumps(summary, indent=2, default=str))


def _load_run(run_dir: str, need=("model",), ignore=()):
    """A verified run: its manifest and its model (the data: `runs.load_splits`, where needed)."""
    from ..store.checkpoint import load_checkpoint
    from ..store.runs import FILES, read_manifest

    info = read_manifest(run_dir, need=need, ignore=ignore)
    return info, load_checkpoint(Path(run_dir) / FILES["model"], expect_class=info["class"])


def cmd_evaluate(args) -> None:
    """Evaluate a training run: prediction error on its held-out split, or closed loop."""
    from ..evaluate import closed_loop, prediction_error
    from ..store.runs import load_splits

    if args.what == "prediction":
        info, model = _load_run(args.run)
        _, val = load_splits(info, args.run)
        if val is None:
            raise CLIError(f"{Path(args.run) / 'run.json'}: the run has no held-out data (trained with "
                           "--val-fraction 0); nothing to evaluate on")
        err = prediction_error(model, val)
        print(json.dumps({str(h): list(v) for h, v in err.items()}))
        return
    from ..store.checkpoint import load_q
    from ..control.policy import LatentQPolicy
    from ..store.runs import FILES

    info, model = _load_run(args.run, need=("model", "q"))
    if info["knob"] not in KNOB_NAMES:
        raise CLIError(f"{Path(args.run) / 'run.json'}: knob {info['knob']!r} is not a simulator knob "
                       f"({', '.join(KNOB_NAMES)}); closed-loop evaluation needs one")
    if "normaliser" in info["files"]:
        raise CLIError(f"{Path(args.run) / 'run.json'}: the run reads normalised frames (normaliser.json); "
                       "closed-loop evaluation feeds the simulator's frames unnormalised and is not supported")
    q = load_q(Path(args.run) / FILES["q"])
    r = closed_loop(LatentQPolicy(model, q), info["knob"], args.episodes, seed=args.seed)
    print(json.dumps({k: r[k] for k in ("rate", "ci95", "episodes", "failures", "timing")}))


def cmd_qlearn(args) -> None:
    """Algorithm 1 on a training run's representation; writes RUN/q.pt, then updates run.json."""
    import dataclasses

    from ..store.checkpoint import save_q
    from ..store.fileio import output_folder
    from ..learn.qlearn import QConfig, train_q
    from ..store.runs import FILES, load_splits, write_manifest

    run = Path(args.run)
    qpath = run / FILES["q"]
    if qpath.exists() and not args.force:
        raise CLIError(f"{qpath} exists; pass --force to overwrite")
    if not run.is_dir():
        raise CLIError(f"{run} is not a training run (no such folder; `haptic-click train --out {run}` makes one)")
    with output_folder(run):
        info, model = _load_run(args.run, ignore=("q",))  # whatever q.pt is, it is replaced
        train, _ = load_splits(info, args.run)
        cfg = QConfig(iterations=args.iterations, seed=info["seed"])
        q, hist = train_q(model, train, explore=not args.no_explore, config=cfg, progress=not args.quiet)
        save_q(q, qpath, overwrite=True)
        fields = {k: v for k, v in info.items() if k not in ("format", "schema_version", "files", "versions")}
        fields["q"] = {**dataclasses.asdict(cfg), "explore": not args.no_explore}
        write_manifest(run, fields, roles=(*(r for r in info["files"] if r != "q"), "q"))
    print(f"Q-network written to {qpath} (final loss {hist['loss'][-1]:.4f})")


def _port(text: str) -> int:
    """argparse type: a TCP port, 1..65535."""
    v = _parsed(text, int, "a port number 1..65535")
    if not 1 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 1..65535, got {v}")
    return v


def _seed_list(text: str) -> tuple[int, ...]:
    """argparse type: "0,1,2" -> (0, 1, 2), distinct non-negative integers."""
    try:
        seeds = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds


def cmd_reproduce(args) -> None:
    """Every row of Tables I and II on the three knobs."""
    import dataclasses

    from ..reproduce.pipeline import ReproduceConfig, reproduce

    if args.seed is not None and args.seeds is not None:
        raise CLIError("give --seed or --seeds, not both")
    seeds = args.seeds if args.seeds is not None else ((args.seed,) if args.seed is not None else None)
    cfg = ReproduceConfig.preset(args.quick, seeds=seeds)
    if args.knobs:
        cfg = dataclasses.replace(cfg, knobs=tuple(args.knobs))
    if args.episodes:
        cfg = dataclasses.replace(cfg, episodes=args.episodes)
    if args.epochs:
        cfg = dataclasses.replace(cfg, elbo=dataclasses.replace(cfg.elbo, epochs=args.epochs))
    if args.q_iterations:
        cfg = dataclasses.replace(cfg, q=dataclasses.replace(cfg.q, iterations=args.q_iterations),
                                  q_paper=dataclasses.replace(cfg.q_paper, iterations=args.q_iterations))
    res = reproduce(cfg, args.out, force=args.force, progress=not args.quiet)
    print((Path(args.out) / "tables.md").read_text())
    print(f"wrote {Path(args.out) / 'results.json'} in {res['wall_time_s']:.0f} s")


def cmd_view(args) -> None:
    """Serve the 3D viewer of recorded (or closed-loop) episodes on 127.0.0.1."""
    try:
        from ..widgets.viewer import serve
    except ImportError as e:  # the interactive layer is an extra
        raise CLIError(f"the viewer needs the [notebooks] extra ({e})") from None
    from ..widgets.viewer import episodes_for_cli

    episodes = episodes_for_cli(args.knob, run=args.run, episode=args.episode, seed=args.seed)
    serve(episodes, port=args.port, block=True)


COMMANDS = {"simulate": cmd_simulate, "import": cmd_import, "train": cmd_train, "evaluate": cmd_evaluate,
            "qlearn": cmd_qlearn, "reproduce": cmd_reproduce, "view": cmd_view}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = _Parser(prog="haptic-click", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("simulate", help="collect a dataset with the chance controller")
    s.add_argument("--knob", choices=KNOB_NAMES)
    s.add_argument("--success", type=_nonneg_int, default=100, help="successful episodes to keep")
    s.add_argument("--failure", type=_nonneg_int, default=100, help="failed episodes to keep")
    s.add_argument("--seed", type=_nonneg_int, default=0)
    s.add_argument("--out", required=True, help="output .npz (or folder with --standard)")
    s.add_argument("--standard", help="build a whole standard dataset (e.g. knobs-v2) into --out")
    s.add_argument("--force", action="store_true", help="overwrite existing output")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    i = sub.add_parser("import", help="import CSV recordings (your own sensor) into a dataset .npz")
    i.add_argument("path", help="a CSV file, a folder of CSV files, or a folder of recording folders")
    i.add_argument("--out", required=True, help="output .npz")
    i.add_argument("--obs", required=True, help="observation columns: comma-separated names or globs (txl*)")
    i.add_argument("--actions", required=True, help="action columns (continuous unless --discrete-actions)")
    i.add_argument("--rewards", help="column of per-step expert labels in {-1, 0, 1} (default all 0)")
    i.add_argument("--success", help="column with one success flag per recording (1/0, true/false, yes/no)")
    i.add_argument("--fields", help="per-recording columns kept as truth (comma-separated)")
    i.add_argument("--time", help="time column (s) joining the files of a recording (default: by row, "
                   "cut to the shortest)")
    i.add_argument("--rate", type=_pos_float, help="resample to this many Hz (needs --time)")
    i.add_argument("--dedupe", action="store_true", help="drop rows whose observations repeat the previous row")
    i.add_argument("--max-trim", type=_nonneg_int, default=2, help="rows the files of a recording may differ by")
    i.add_argument("--discrete-actions", action="store_true", help="the action column holds phases 0..n-1")
    i.add_argument("--n-actions", type=_pos_int, help="number of phases (with --discrete-actions)")
    i.add_argument("--force", action="store_true", help="overwrite existing output")
    t = sub.add_parser("train", help="train a representation (ours, lstm, non_recurrent)")
    t.add_argument("--knob", choices=KNOB_NAMES, default=None,
                   help="the knob (default: the data's own, or stirrer for knobs-v2); must match --data")
    t.add_argument("--data", help="a HapticDataset .npz (default: knobs-v2 for --knob)")
    t.add_argument("--model", choices=("ours", "lstm", "non_recurrent"), default="ours")
    t.add_argument("--val", help="held-out .npz for early stopping and evaluation (no split of --data)")
    t.add_argument("--val-fraction", type=_fraction, default=None,
                   help="share of --data held out (default 0.2; 0 = none, no early stopping)")
    t.add_argument("--split-by", help="a per-episode truth field (e.g. recording): whole groups on one side")
    t.add_argument("--normalise", choices=("none", "zscore", "grasp"), default="none",
                   help="fit a normaliser on the training split, apply it to every split (normaliser.json)")
    t.add_argument("--epochs", type=_pos_int, default=40)
    t.add_argument("--optimizer", choices=("adam", "adadelta"), default="adam")
    t.add_argument("--lr", type=_pos_float, default=None, help="learning rate (default 1e-3 for adam)")
    t.add_argument("--batch-size", type=_pos_int, default=None, help="sequences per batch (default 32)")
    t.add_argument("--patience", type=_pos_int, default=None, help="early-stopping patience (default 20)")
    t.add_argument("--free-nats", type=_nonneg_float, default=None, help="free nats (default: ours 3, else 0)")
    t.add_argument("--latent-dim", type=_pos_int, default=None, help="state size (default 16)")
    t.add_argument("--hidden-dim", type=_pos_int, default=None, help="network width (default 128)")
    t.add_argument("--seed", type=_nonneg_int, default=0)
    t.add_argument("--out", required=True, help="run folder")
    t.add_argument("--force", action="store_true")
    t.add_argument("--quiet", action="store_true")
    e = sub.add_parser("evaluate", help="evaluate a run: prediction error or closed-loop success")
    e.add_argument("what", choices=("prediction", "closed-loop"))
    e.add_argument("--run", required=True)
    e.add_argument("--episodes", type=_pos_int, default=200)
    e.add_argument("--seed", type=_nonneg_int, default=0)
    q = sub.add_parser("qlearn", help="offline deep Q-learning (Algorithm 1) on a run's representation")
    q.add_argument("--run", required=True)
    q.add_argument("--iterations", type=_pos_int, default=150)
    q.add_argument("--no-explore", action="store_true", help="train on D_gt alone")
    q.add_argument("--force", action="store_true")
    q.add_argument("--quiet", action="store_true")
    r = sub.add_parser("reproduce", help="train and evaluate every row of Tables I and II")
    r.add_argument("--quick", action="store_true", help="small budgets (<= 3 min; seed 0 unless given)")
    r.add_argument("--seed", type=_nonneg_int, default=None, help="one seed (data, models, evaluation)")
    r.add_argument("--seeds", type=_seed_list, default=None,
                   help="comma-separated seeds, one full run each (default: 0,1,2; --quick: 0)")
    r.add_argument("--out", default="runs/reproduce")
    r.add_argument("--knobs", nargs="+", choices=KNOB_NAMES)
    r.add_argument("--episodes", type=_pos_int, help="evaluation episodes per cell (override)")
    r.add_argument("--epochs", type=_pos_int, help="training epochs (override; for smoke tests)")
    r.add_argument("--q-iterations", type=_pos_int, help="Algorithm 1 iterations (override)")
    r.add_argument("--force", action="store_true")
    r.add_argument("--quiet", action="store_true")
    v = sub.add_parser("view", help="3D viewer of episodes (viser, 127.0.0.1)")
    v.add_argument("--knob", choices=KNOB_NAMES, default="fan")
    v.add_argument("--run", help="a reproduce output folder: episodes under the learned policy")
    v.add_argument("--episode", type=_nonneg_int, default=0)
    v.add_argument("--seed", type=_nonneg_int, default=0)
    v.add_argument("--port", type=_port, default=None,
                   help="serve on this port (an error if busy); default: any free port")
    return p


class Terminated(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so that every ``finally`` (temp files, locks) runs."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _message(err: BaseException) -> str:
    """One line for an error: an OSError we built carries its text without the ``[Errno N]`` prefix."""
    if isinstance(err, OSError) and err.strerror and err.filename is None and len(err.args) == 2:
        return err.strerror
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `haptic-click` console script.

    Exit status: 0 done, 2 bad input or a failed check (one line on stderr),
    130 interrupted (Ctrl-C), 143 terminated (SIGTERM); temp files are removed
    and output folders unlocked on every path.
    """
    import signal
    import threading

    in_main = threading.current_thread() is threading.main_thread()  # signals can only be set there
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if in_main else None
    command = "?"
    try:
        parser = build_parser()
        argv = list(sys.argv[1:] if argv is None else argv)
        args = parser.parse_args(argv)
        args.argv, command = argv, args.command
        COMMANDS[args.command](args)
    except (CLIError, ValueError, OSError, RuntimeError) as e:
        print(f"haptic-click {command}: error: {_message(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"haptic-click {command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"haptic-click {command}: terminated", file=sys.stderr)
        return 143
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)
    return 0


if __name__ == "__main__":
    sys.exit(main())
