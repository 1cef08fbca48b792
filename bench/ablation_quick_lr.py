"""Does the quick run's 40-epoch ELBO budget leave `ours` unconverged, and does a larger step fix it?

For each knob:seed and ELBO learning rate (and batch size), trains `ours` at the quick run's
budget (`ReproduceConfig.preset(True)`, 40 epochs, no early stopping) with that Adam step, scores
its "clicked yet" probe on the held-out split, trains the quick run's Q ensemble (five, jointly)
and runs it closed loop on 200 episodes of the "tune" stream (never the episodes `reproduce`
reports). Prints one line per run and writes JSON (`--out`); asserts nothing.

    python bench/ablation_quick_lr.py [--pairs speaker:0 speaker:1] [--lrs 0.001 0.003] [--batch-sizes 32]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import time
from pathlib import Path


def run(knob: str, seed: int, lr: float, batch_size: int, episodes: int) -> dict:
    import torch

    from haptic_click.control.closed_loop import closed_loop
    from haptic_click.evaluate.latent import clicked_probe
    from haptic_click.control.policy import LatentQPolicy, plan_hold_steps
    from haptic_click.learn.qlearn import train_q
    from haptic_click.reproduce import ReproduceConfig
    from haptic_click.data.standard import dataset_for_seed
    from haptic_click.learn.train import train_elbo

    torch.set_num_threads(1)
    cfg = ReproduceConfig.preset(True)
    data = dataset_for_seed(knob, seed)
    train, val = data.split(cfg.val_fraction, seed=seed)
    model = cfg.ours_model(data.obs_dim, data.n_actions, seed)
    t0 = time.time()
    hist = train_elbo(
        model, train, val, dataclasses.replace(cfg.ours_elbo(seed), lr=lr, batch_size=batch_size), progress=False
    )
    t_elbo = time.time() - t0
    q, _ = train_q(model, train, True, dataclasses.replace(cfg.q, seed=seed), progress=False)
    r = closed_loop(
        LatentQPolicy(model, q, hold_steps=plan_hold_steps(train)), knob, episodes, seed=seed, stream="tune"
    )
    return {
        "knob": knob,
        "seed": seed,
        "lr": lr,
        "batch_size": batch_size,
        "elbo_s": t_elbo,
        "val_loss": hist["val"]["loss"][-1],
        "probe": clicked_probe(model, train, val, seed=seed),
        "rate": r["rate"],
        "failures": r["failures"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--pairs",
        nargs="+",
        default=["stirrer:0", "speaker:0", "fan:0", "stirrer:1", "speaker:1", "fan:1"],
        help="knob:seed",
    )
    ap.add_argument("--lrs", nargs="+", type=float, default=[1e-3, 3e-3])
    ap.add_argument("--batch-sizes", nargs="+", type=int, default=[32])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "quick_lr.json"))
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    runs = []
    for pair, lr, bs in itertools.product(args.pairs, args.lrs, args.batch_sizes):
        knob, seed = pair.split(":")
        r = run(knob, int(seed), lr, bs, args.episodes)
        print(
            f"{knob} seed {seed} lr {lr:g} batch {bs}: probe {r['probe']:.3f}, success {100 * r['rate']:.1f} % "
            f"{r['failures']} (ELBO {r['elbo_s']:.0f} s)",
            flush=True,
        )
        runs.append(r)
        atomic_write_text(
            Path(args.out),
            json.dumps({"script": "bench/ablation_quick_lr.py", "args": vars(args), "runs": runs}, indent=1),
        )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
