"""One function per subcommand of `haptic-click`; each imports what it needs when it runs."""

from __future__ import annotations

import json
from pathlib import Path

from ..sim.knobs import KNOB_NAMES
from ..store.fileio import atomic_write_text
from .types import CLIError
from .view import cmd_view


def _npz_out(args) -> Path:
    """``--out`` of a command that writes one dataset: a new ``.npz`` (unless ``--force``) in an existing folder."""
    out = Path(args.out)
    if out.suffix != ".npz":
        raise CLIError(f"--out must end in .npz, got {out}")
    if out.exists() and not args.force:
        raise CLIError(f"{out} exists; pass --force to overwrite")
    if not out.parent.exists():
        raise CLIError(f"folder {out.parent} does not exist")
    return out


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
            manifest = build_standard(
                args.standard, out, overwrite=args.force, progress=not args.quiet, calibrate=calibrate_standard
            )
        print(json.dumps(manifest, indent=2))
        return
    from ..data.collection import collect

    if args.knob is None:
        raise CLIError("--knob is required (or --standard NAME)")
    out = _npz_out(args)
    from ..store.fileio import check_writable

    check_writable(out.parent)  # before the work, not after it
    ds = collect(args.knob, args.success, args.failure, seed=args.seed, progress=not args.quiet)
    ds.meta["command"] = " ".join(["haptic-click", *args.argv])
    ds.save(out, overwrite=args.force)
    summary = ds.summary()
    summary["path"] = str(out)
    print(json.dumps(summary, indent=2, default=str))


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

    from ..reproduce.config import ReproduceConfig
    from ..reproduce.pipeline import build_models

    from ..learn.train import ELBOConfig

    base = ReproduceConfig()
    lr = args.lr if args.lr is not None else (base.elbo.lr if args.optimizer == base.elbo.optimizer else None)
    elbo = ELBOConfig(epochs=args.epochs, optimizer=args.optimizer, lr=lr)  # patience 20 unless given
    for flag, key in (("batch_size", "batch_size"), ("patience", "patience"), ("free_nats", "free_nats")):
        if getattr(args, flag) is not None:
            elbo = dataclasses.replace(elbo, **{key: getattr(args, flag)})
    sizes = {k: getattr(args, k) for k in ("latent_dim", "hidden_dim") if getattr(args, k) is not None}
    cfg = dataclasses.replace(
        base, elbo=elbo, **sizes, **({"ours_free_nats": args.free_nats} if args.free_nats is not None else {})
    )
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
        write_manifest(
            out,
            {
                "model": args.model,
                "class": type(model).__name__,
                "knob": knob,
                "data": record,
                "seed": args.seed,
                "elbo": dataclasses.asdict(cfg),
                **split,
                "normalise": None if norm is None else norm.kind,
                "actions": data.action_kind,
                "n_actions": data.n_actions,
                "config": model.config,
            },
            roles=roles,
        )
    print(f"trained {args.model} on {len(train)} sequences; checkpoint {out / FILES['model']}")


def cmd_import(args) -> None:
    """Import CSV recordings into a HapticDataset .npz and print its summary."""
    from ..store.fileio import check_writable
    from ..data.normalise import check_scale
    from ..data.recordings import load_recordings

    out = _npz_out(args)
    check_writable(out.parent)
    ds = load_recordings(
        args.path,
        args.obs,
        args.actions,
        rewards=args.rewards,
        success=args.success,
        fields=args.fields or (),
        time=args.time,
        rate=args.rate,
        dedupe=args.dedupe,
        max_trim=args.max_trim,
        discrete_actions=args.discrete_actions,
        n_actions=args.n_actions,
        meta={"command": " ".join(["haptic-click", *args.argv])},
    )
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
            raise CLIError(
                f"{Path(args.run) / 'run.json'}: the run has no held-out data (trained with "
                "--val-fraction 0); nothing to evaluate on"
            )
        err = prediction_error(model, val)
        print(json.dumps({str(h): list(v) for h, v in err.items()}))
        return
    from ..store.checkpoint import load_q
    from ..control.policy import LatentQPolicy
    from ..store.runs import FILES

    info, model = _load_run(args.run, need=("model", "q"))
    if info["knob"] not in KNOB_NAMES:
        raise CLIError(
            f"{Path(args.run) / 'run.json'}: knob {info['knob']!r} is not a simulator knob "
            f"({', '.join(KNOB_NAMES)}); closed-loop evaluation needs one"
        )
    if "normaliser" in info["files"]:
        raise CLIError(
            f"{Path(args.run) / 'run.json'}: the run reads normalised frames (normaliser.json); "
            "closed-loop evaluation feeds the simulator's frames unnormalised and is not supported"
        )
    q = load_q(Path(args.run) / FILES["q"])
    hold = (info.get("q") or {}).get("hold_steps")  # runs of 0.1.0 have none: Q picks every phase
    if hold is not None and (isinstance(hold, bool) or not isinstance(hold, int) or hold < 0):
        raise CLIError(f"{Path(args.run) / 'run.json'}: q.hold_steps must be a non-negative integer, got {hold!r}")
    r = closed_loop(LatentQPolicy(model, q, hold_steps=hold), info["knob"], args.episodes, seed=args.seed)
    print(json.dumps({k: r[k] for k in ("rate", "ci95", "episodes", "failures", "timing")}))


def _q_settings(paper: bool, train):
    """``(QConfig, hold_steps)``: `reproduce`'s ``ours`` (its Q-learning, the recorded plans' hold),
    or with `paper` Algorithm 1 as written, Q choosing every phase (``ours_paper``)."""
    from ..control.policy import plan_hold_steps
    from ..reproduce.config import ReproduceConfig

    base = ReproduceConfig()
    if paper:
        return base.q_paper, None
    return base.q, (plan_hold_steps(train) if base.fixed_hold else None)


def cmd_qlearn(args) -> None:
    """Algorithm 1 on a training run's representation; writes RUN/q.pt, then updates run.json."""
    import dataclasses

    from ..store.checkpoint import save_q
    from ..store.fileio import output_folder
    from ..learn.qlearn import train_q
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
        cfg, hold = _q_settings(args.paper, train)
        budget = {"iterations": args.iterations} if args.iterations else {}
        cfg = dataclasses.replace(cfg, seed=info["seed"], **budget)
        q, hist = train_q(model, train, explore=not args.no_explore, config=cfg, progress=not args.quiet)
        save_q(q, qpath, overwrite=True)
        fields = {k: v for k, v in info.items() if k not in ("format", "schema_version", "files", "versions")}
        fields["q"] = {**dataclasses.asdict(cfg), "explore": not args.no_explore, "hold_steps": hold}
        write_manifest(run, fields, roles=(*(r for r in info["files"] if r != "q"), "q"))
    print(f"Q-network written to {qpath} (final loss {hist['loss'][-1]:.4f})")


def cmd_reproduce(args) -> None:
    """Every row of Tables I and II on the three knobs."""
    import dataclasses

    from ..reproduce.config import ReproduceConfig
    from ..reproduce.run import reproduce

    if args.seed is not None and args.seeds is not None:
        raise CLIError("give --seed or --seeds, not both")
    seeds = args.seeds if args.seeds is not None else ((args.seed,) if args.seed is not None else None)
    data = {"data_episodes": args.data_episodes} if args.data_episodes else {}
    cfg = ReproduceConfig.preset(args.quick, seeds=seeds, **data)  # the epochs follow the data's size
    if args.knobs:
        cfg = dataclasses.replace(cfg, knobs=tuple(args.knobs))
    if args.episodes:
        cfg = dataclasses.replace(cfg, episodes=args.episodes)
    if args.epochs:  # every representation's, ours' too
        cfg = dataclasses.replace(cfg, elbo=dataclasses.replace(cfg.elbo, epochs=args.epochs), ours_epochs=args.epochs)
    if args.workers:
        cfg = dataclasses.replace(cfg, workers=args.workers)
    if args.q_iterations:
        cfg = dataclasses.replace(
            cfg,
            q=dataclasses.replace(cfg.q, iterations=args.q_iterations),
            q_paper=dataclasses.replace(cfg.q_paper, iterations=args.q_iterations),
        )
    res = reproduce(cfg, args.out, force=args.force, progress=not args.quiet)
    print((Path(args.out) / "tables.md").read_text())
    print(f"wrote {Path(args.out) / 'results.json'} in {res['wall_time_s']:.0f} s")


COMMANDS = {
    "simulate": cmd_simulate,
    "import": cmd_import,
    "train": cmd_train,
    "evaluate": cmd_evaluate,
    "qlearn": cmd_qlearn,
    "reproduce": cmd_reproduce,
    "view": cmd_view,
}
