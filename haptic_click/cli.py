"""The `haptic-click` command: simulate, train, evaluate, qlearn, reproduce, view.

Every subcommand validates its arguments and prints a one-line error (no
traceback) with a non-zero exit status on bad input. Outputs are never
overwritten without `--force`.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .fileio import atomic_write_text

KNOB_NAMES = ("stirrer", "speaker", "fan")


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {v}")
    return v


def _pos_int(text: str) -> int:
    v = _nonneg_int(text)
    if v == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return v


def cmd_simulate(args) -> None:
    """Collect a dataset with the chance controller and print its summary."""
    from .standard import build_standard

    if args.standard:
        out = Path(args.out)
        if out.exists() and any(out.iterdir()) and not args.force:
            raise CLIError(f"{out} exists and is not empty; pass --force to overwrite")
        manifest = build_standard(args.standard, out, overwrite=args.force, progress=not args.quiet)
        print(json.dumps(manifest, indent=2))
        return
    from .sim import collect

    if args.knob is None:
        raise CLIError("--knob is required (or --standard NAME)")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise CLIError(f"--out must end in .npz, got {out}")
    if out.exists() and not args.force:
        raise CLIError(f"{out} exists; pass --force to overwrite")
    if not out.parent.exists():
        raise CLIError(f"folder {out.parent} does not exist")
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


def _load_data(args):
    from .data import HapticDataset
    from .standard import load_standard

    if getattr(args, "data", None):
        return HapticDataset.load(args.data)
    return load_standard("knobs-v2", args.knob)


def cmd_train(args) -> None:
    """Train one representation on a dataset; writes RUN/model.pt, history.json, config.json."""
    import dataclasses

    from .models import MODELS
    from .train import ELBOConfig, save_checkpoint, train_elbo

    out = Path(args.out)
    if (out / "model.pt").exists() and not args.force:
        raise CLIError(f"{out / 'model.pt'} exists; pass --force to overwrite")
    data = _load_data(args)
    train, val = data.split(0.2, seed=args.seed)
    cls = MODELS[args.model]
    model = cls(data.obs_dim, data.n_actions, seed=args.seed)
    cfg = ELBOConfig(epochs=args.epochs, seed=args.seed, optimizer=args.optimizer)
    hist = train_elbo(model, train, val, cfg, progress=not args.quiet)
    out.mkdir(parents=True, exist_ok=True)
    save_checkpoint(model, out / "model.pt", overwrite=True)
    data_path = str(Path(args.data).resolve()) if args.data else None
    run = {"model": args.model, "knob": args.knob, "data": data_path, "seed": args.seed,
           "elbo": dataclasses.asdict(cfg), "val_fraction": 0.2}
    atomic_write_text(out / "run.json", json.dumps(run, indent=2))
    atomic_write_text(out / "history.json", json.dumps(hist, indent=1, default=float))
    print(f"trained {args.model} on {len(train)} sequences; checkpoint {out / 'model.pt'}")


def _load_run(run_dir: str):
    from .train import load_checkpoint

    run = Path(run_dir)
    if not (run / "run.json").exists() or not (run / "model.pt").exists():
        raise CLIError(f"{run} is not a training run (needs run.json and model.pt from `haptic-click train`)")
    info = json.loads((run / "run.json").read_text())
    return info, load_checkpoint(run / "model.pt")


def cmd_evaluate(args) -> None:
    """Evaluate a training run: prediction error on its held-out split, or closed loop."""
    from .data import HapticDataset
    from .evaluate import closed_loop, prediction_error
    from .standard import load_standard

    info, model = _load_run(args.run)
    data = HapticDataset.load(info["data"]) if info.get("data") else load_standard("knobs-v2", info["knob"])
    train, val = data.split(info["val_fraction"], seed=info["seed"])
    if args.what == "prediction":
        err = prediction_error(model, val)
        print(json.dumps({str(h): list(v) for h, v in err.items()}))
        return
    from .policy import LatentQPolicy
    from .qlearn import load_q

    qpath = Path(args.run) / "q.pt"
    if not qpath.exists():
        raise CLIError(f"{qpath} is missing; run `haptic-click qlearn --run {args.run}` first")
    r = closed_loop(LatentQPolicy(model, load_q(qpath)), info["knob"], args.episodes, seed=args.seed)
    print(json.dumps({k: r[k] for k in ("rate", "ci95", "episodes", "failures", "timing")}))


def cmd_qlearn(args) -> None:
    """Algorithm 1 on a training run's representation; writes RUN/q.pt."""
    from .data import HapticDataset
    from .qlearn import QConfig, save_q, train_q
    from .standard import load_standard

    info, model = _load_run(args.run)
    qpath = Path(args.run) / "q.pt"
    if qpath.exists() and not args.force:
        raise CLIError(f"{qpath} exists; pass --force to overwrite")
    data = HapticDataset.load(info["data"]) if info.get("data") else load_standard("knobs-v2", info["knob"])
    train, _ = data.split(info["val_fraction"], seed=info["seed"])
    q, hist = train_q(model, train, explore=not args.no_explore,
                      config=QConfig(iterations=args.iterations, seed=info["seed"]), progress=not args.quiet)
    save_q(q, qpath, overwrite=True)
    print(f"Q-network written to {qpath} (final loss {hist['loss'][-1]:.4f})")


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

    from .reproduce import ReproduceConfig, reproduce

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
        from .widgets.viewer import serve
    except ImportError as e:  # the interactive layer is an extra
        raise CLIError(f"the viewer needs the [notebooks] extra ({e})") from None
    from .widgets.viewer import episodes_for_cli

    episodes = episodes_for_cli(args.knob, run=args.run, episode=args.episode, seed=args.seed)
    serve(episodes, port=args.port, block=True)


COMMANDS = {"simulate": cmd_simulate, "train": cmd_train, "evaluate": cmd_evaluate, "qlearn": cmd_qlearn,
            "reproduce": cmd_reproduce, "view": cmd_view}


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
    t = sub.add_parser("train", help="train a representation (ours, lstm, non_recurrent)")
    t.add_argument("--knob", choices=KNOB_NAMES, default="stirrer")
    t.add_argument("--data", help="a HapticDataset .npz (default: knobs-v2 for --knob)")
    t.add_argument("--model", choices=("ours", "lstm", "non_recurrent"), default="ours")
    t.add_argument("--epochs", type=_pos_int, default=40)
    t.add_argument("--optimizer", choices=("adam", "adadelta"), default="adam")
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
    v.add_argument("--port", type=_nonneg_int, default=None)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `haptic-click` console script."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        COMMANDS[args.command](args)
    except CLIError as e:
        print(f"haptic-click {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, OSError, RuntimeError) as e:
        print(f"haptic-click {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
