"""What does a change of the quick run's settings do to `ours`: its probe, its success and its CPU time?

For each knob:seed and each variant (a name and overrides of `ReproduceConfig.preset(True)`), trains
`ours` at that budget, scores its "clicked yet" probe on the held-out split, trains its Q ensemble and
runs it closed loop on episodes of the "tune" stream (never the episodes `reproduce` reports). Prints
one line per run with the CPU seconds of the ELBO and of Q-learning and the held-out prediction
error at 1 / 5 / 10 steps, and writes JSON (`--out`);
asserts nothing. With ``--cache DIR`` a trained `ours` (and its probe) is kept per knob, seed and
non-Q overrides, so variants that change only Q-learning share one ELBO run.

The quick preset trains at half the full run's steps with 50 Q iterations since
`bench/results/ablation_quick_budget.json`; the results files before it were measured at the full
run's steps with 100 iterations, which ``ours_epochs=4,elbo.epochs=10,q.iterations=100`` restores.

An override is ``key=value``: a field of `ReproduceConfig` (``hidden_dim=64``), of its `ELBOConfig`
(``elbo.epochs=20``) or of its `QConfig` (``q.imagined_reward=model``); values are Python literals,
else strings. ``q_data=N`` trains the Q ensemble instead on the training split of N + N freshly
collected sequences (collection seed 1000 + seed), the representation on its own data: whether
more data helps the representation or Q-learning. Variants run in parallel processes (one torch thread each).

    python bench/ablation_quick.py --variants base "h64:hidden_dim=64" "lr1e-3:elbo.lr=0.001" \
        [--pairs speaker:0 fan:1] [--episodes 200] [--workers 2]
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import itertools
import json
import multiprocessing
import time
from pathlib import Path

NEW_FIELD_DEFAULTS = {"ours_recognition_actions": False, "ours_memory": None}
"""`ReproduceConfig` fields added after the cache's keys were fixed, with their defaults."""

PAIRS = ["stirrer:0", "speaker:0", "fan:0", "stirrer:1", "speaker:1", "fan:1"]


def parse_variant(text: str) -> tuple[str, dict]:
    """``"name:key=value,key=value"`` (or a bare name: no overrides) -> (name, {key: value})."""
    name, _, rest = text.partition(":")
    overrides = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq:
            raise SystemExit(f"variant {text!r}: {item!r} is not key=value")
        try:
            overrides[key.strip()] = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError):
            overrides[key.strip()] = value.strip()
    return name, overrides


def configure(overrides: dict):
    """The quick preset with `overrides` applied (``elbo.`` and ``q.`` keys go to those configs)."""
    from haptic_click.reproduce import ReproduceConfig

    cfg = ReproduceConfig.preset(True)
    top = {k: v for k, v in overrides.items() if "." not in k and k != "q_data"}
    for part in ("elbo", "q"):
        sub = {k.split(".", 1)[1]: v for k, v in overrides.items() if k.startswith(part + ".")}
        if sub:
            try:
                top[part] = dataclasses.replace(getattr(cfg, part), **sub)
            except TypeError as err:
                raise SystemExit(f"bad {part}. override in {overrides}: {err}") from None
    unknown = [k for k in overrides if "." in k and k.split(".", 1)[0] not in ("elbo", "q")]
    unknown += [k for k in top if k not in {f.name for f in dataclasses.fields(cfg)}]
    if unknown:
        raise SystemExit(f"unknown override(s) {unknown}: use a ReproduceConfig field, elbo.<field> or q.<field>")
    return dataclasses.replace(cfg, **top)


def trained_ours(cfg, knob: str, seed: int, train, val, cache: str | None):
    """`ours` trained at `cfg` with its validation loss, probe and ELBO CPU time, from `cache` if there.

    The cache key is the whole resolved configuration except Q-learning's, so a changed preset
    never serves a model trained under another one.
    """
    from haptic_click.evaluate.latent import clicked_probe
    from haptic_click.learn.train import train_elbo
    from haptic_click.store.checkpoint import load_checkpoint, save_checkpoint
    from haptic_click.store.fileio import atomic_write_text

    stem = None
    if cache:
        import hashlib

        # unset (None) fields, and fields added since at their defaults, are left out, so a new
        # option keeps the older models' keys
        key = {
            k: v
            for k, v in dataclasses.asdict(cfg).items()
            if k not in ("q", "q_paper") and v is not None and NEW_FIELD_DEFAULTS.get(k, object()) != v
        }
        digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
        stem = Path(cache) / f"{knob}_{seed}_{digest}"
        if stem.with_suffix(".json").exists():
            model, scores = load_checkpoint(stem.with_suffix(".pt")), json.loads(stem.with_suffix(".json").read_text())
            if "prediction" not in scores:  # cached before the prediction error was recorded
                scores["prediction"] = _prediction(model, val)
                atomic_write_text(stem.with_suffix(".json"), json.dumps(scores))
            return model, scores
    model = cfg.ours_model(train.obs_dim, train.n_actions, seed)
    t0 = time.process_time()
    hist = train_elbo(model, train, val, cfg.ours_elbo(seed, knob), progress=False)
    scores = {"elbo_cpu_s": round(time.process_time() - t0, 1), "val_loss": hist["val"]["loss"][-1]}
    scores["probe"] = clicked_probe(model, train, val, seed=seed)
    scores["prediction"] = _prediction(model, val)
    if stem is not None:
        stem.parent.mkdir(parents=True, exist_ok=True)
        save_checkpoint(model, stem.with_suffix(".pt"), overwrite=True)
        atomic_write_text(stem.with_suffix(".json"), json.dumps(scores))
    return model, scores


def _prediction(model, val) -> dict:
    """Mean held-out L2 error at 1 / 5 / 10 steps, by horizon."""
    from haptic_click.evaluate.prediction import prediction_error

    return {str(h): float(m) for h, (m, _) in prediction_error(model, val).items()}


def run(job: tuple) -> dict:
    """One (knob, seed, variant): ELBO (or the cached model), probe, Q ensemble, tune-stream success."""
    knob, seed, name, overrides, episodes, cache = job
    import torch

    from haptic_click.control.closed_loop import closed_loop
    from haptic_click.control.policy import LatentQPolicy, plan_hold_steps
    from haptic_click.data.collection import collect
    from haptic_click.reproduce.pipeline import knob_data
    from haptic_click.learn.qlearn import train_q

    torch.set_num_threads(1)
    cfg = configure(overrides)
    train, val = knob_data(knob, cfg, seed)
    model, scores = trained_ours(cfg, knob, seed, train, val, cache)
    q_train = train
    if "q_data" in overrides:  # Q-learning on more (fresh) sequences than the representation saw
        n = int(overrides["q_data"])
        q_train, _ = collect(knob, n, n, seed=1000 + seed, progress=False).split(cfg.val_fraction, seed=seed)
    t1 = time.process_time()
    q, _ = train_q(model, q_train, True, dataclasses.replace(cfg.q, seed=seed), progress=False)
    t2 = time.process_time()
    hold = plan_hold_steps(train) if cfg.fixed_hold else None
    r = closed_loop(LatentQPolicy(model, q, hold_steps=hold), knob, episodes, seed=seed, stream="tune")
    return {
        "knob": knob,
        "seed": seed,
        "variant": name,
        "overrides": overrides,
        **scores,
        "q_cpu_s": round(t2 - t1, 1),
        "rate": r["rate"],
        "failures": r["failures"],
        "stop_delay_s": r["timing"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", default=["base"], help="name:key=value,key=value")
    ap.add_argument("--pairs", nargs="+", default=PAIRS, help="knob:seed")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", default=None, help="folder of trained `ours` models shared by Q-only variants")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "ablation_quick.json"))
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    variants = [parse_variant(v) for v in args.variants]
    for _, overrides in variants:
        configure(overrides)  # a bad override fails here, before any training
    for pair in args.pairs:
        knob, colon, seed = pair.partition(":")
        if not colon or not seed.isdigit():
            raise SystemExit(f"--pairs {pair!r}: expected knob:seed, e.g. speaker:0")
    jobs = [
        (knob, int(seed), name, overrides, args.episodes, args.cache)
        for (name, overrides), pair in itertools.product(variants, args.pairs)
        for knob, seed in [pair.split(":")]
    ]
    runs = []
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for r in pool.imap_unordered(run, jobs):
            pred = " / ".join(f"{v:.3f}" for v in r.get("prediction", {}).values()) or "-"
            print(
                f"{r['variant']:>12s} {r['knob']:>8s} seed {r['seed']}: probe {r['probe']:.3f}, "
                f"success {100 * r['rate']:5.1f} % {r['failures']} (CPU: ELBO {r['elbo_cpu_s']:.0f} s, "
                f"Q {r['q_cpu_s']:.0f} s), prediction {pred}",
                flush=True,
            )
            runs.append(r)
            atomic_write_text(
                Path(args.out),
                json.dumps({"script": "bench/ablation_quick.py", "args": vars(args), "runs": runs}, indent=1),
            )
    for name, _ in variants:
        mine = [r for r in runs if r["variant"] == name]
        rates = [100 * r["rate"] for r in mine]
        print(
            f"{name:>12s}: success mean {sum(rates) / len(rates):.1f} %, min {min(rates):.1f} %, "
            f"CPU per pair {sum(r['elbo_cpu_s'] + r['q_cpu_s'] for r in mine) / len(mine):.0f} s"
        )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
