"""Ablation of the control side: which changes make the learned policy win, over seeds.

For every knob and seed (seed 0: knobs-v2; other seeds or sizes: freshly collected data), trains
ours once per representation variant (the ELBO settings of `reproduce`, with or without
a heavier reward term) and then one Q-network per Q-learning row, and runs each policy on
200 fresh evaluation episodes. Rows change one thing at a time from the paper's
Algorithm 1 (`QConfig()` defaults, Q also choosing the hold), so each change is measured:

- `paper`: Algorithm 1 as written (gamma 0.9, explore from successes, deviation -1, bootstrapped);
- `+ fixed hold`: the hold follows the recorded plans; Q only decides when to stop;
- `+ gamma 0.98`: less compression of "stop now" against "stop one step later";
- `+ deviation ends`: an imagined deviation is terminal (no bootstrap from an imagined state);
- `+ act on means`: Q trains on posterior means, the states the policy acts on;
- `+ model reward, explore all`: imagined rewards from ours' reward head, exploring from every sequence.

Also prints the "clicked yet" probe of each representation (held-out rotating frames).
Writes `bench/results/ablation_control.json`; asserts nothing.

    python bench/ablation_control.py [--knobs stirrer fan] [--seeds 0 1 2] [--epochs 150]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from haptic_click.sim.knobs import KNOB_NAMES

Q_ROWS = {
    "paper": ({}, False),
    "+ fixed hold": ({}, True),
    "+ gamma 0.98": ({"gamma": 0.98}, True),
    "+ deviation ends": ({"gamma": 0.98, "deviation_done": True}, True),
    "+ act on means": ({"gamma": 0.98, "deviation_done": True, "sample_states": False}, True),
    "+ model reward, explore all": (
        {
            "gamma": 0.98,
            "deviation_done": True,
            "sample_states": False,
            "imagined_reward": "model",
            "explore_from": "all",
        },
        True,
    ),
}
"""Q-learning rows: (QConfig overrides, fixed hold)."""
REPRESENTATIONS = {
    "reproduce ELBO": ({}, {}),
    "reward weight 50": ({}, {"reward_weight": 50.0}),
    "reward weight 50 + frame change": ({"recognition_change": True}, {"reward_weight": 50.0}),
    "reward weight 50 + frame change + delta": (
        {"recognition_change": True, "observation_mode": "delta"},
        {"reward_weight": 50.0},
    ),
    "reward weight 200 + frame change + delta": (
        {"recognition_change": True, "observation_mode": "delta"},
        {"reward_weight": 200.0},
    ),
    "reward weight 50 + frame change + delta + latent 32": (
        {"recognition_change": True, "observation_mode": "delta", "latent_dim": 32},
        {"reward_weight": 50.0},
    ),
}
"""Representation variants of ours: (HapticPOMDP keyword overrides, ELBO overrides) of `reproduce`'s."""


def job(args) -> dict:
    knob, seed, rep, epochs, episodes, rows, size = args
    import torch

    torch.set_num_threads(1)
    import haptic_click as hc
    from haptic_click.evaluate.latent import clicked_probe
    from haptic_click.control.policy import LatentQPolicy, plan_hold_steps
    from haptic_click.learn.qlearn import QConfig, train_q
    from haptic_click.reproduce import ReproduceConfig
    from haptic_click.learn.train import train_elbo

    cfg = ReproduceConfig()
    from haptic_click.data.standard import STANDARD, DEFAULT, dataset_for_seed

    data = (
        dataset_for_seed(knob, seed)
        if size in (None, STANDARD[DEFAULT]["n_success"])
        else hc.collect(knob, size, size, seed=seed, progress=False)
    )
    train, val = data.split(cfg.val_fraction, seed=seed)
    t0 = time.time()
    model_kw, elbo_kw = REPRESENTATIONS[rep]
    model = hc.HapticPOMDP(
        data.obs_dim,
        data.n_actions,
        **{
            "latent_dim": cfg.latent_dim,
            "hidden_dim": cfg.hidden_dim,
            "identity_init_transition": cfg.ours_identity_init,
            "seed": seed,
            **model_kw,
        },
    )
    elbo = hc.ELBOConfig(
        **{**vars(cfg.elbo), "epochs": epochs, "seed": seed, "free_nats": cfg.ours_free_nats, **elbo_kw}
    )
    train_elbo(model, train, val, elbo, progress=False)
    out = {
        "knob": knob,
        "seed": seed,
        "representation": rep,
        "probe": clicked_probe(model, train, val, seed=seed),
        "train_s": time.time() - t0,
        "rows": {},
    }
    hold = plan_hold_steps(train)
    for row in rows:
        over, fixed = Q_ROWS[row]
        q, _ = train_q(model, train, explore=True, config=QConfig(seed=seed, **over), progress=False)
        r = hc.evaluate.closed_loop(
            LatentQPolicy(model, q, hold_steps=hold if fixed else None), knob, episodes, seed=seed
        )
        out["rows"][row] = {"rate": r["rate"], "failures": r["failures"], "timing": r["timing"]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knobs", nargs="+", default=list(KNOB_NAMES), help="knobs to run")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="seeds (new data, models, episodes)")
    ap.add_argument("--epochs", type=int, default=150, help="ELBO epochs (early stopping as in reproduce)")
    ap.add_argument("--episodes", type=int, default=200, help="evaluation episodes per cell")
    ap.add_argument("--reps", nargs="+", default=list(REPRESENTATIONS), help="representation variants")
    ap.add_argument("--rows", nargs="+", default=list(Q_ROWS), help="Q-learning rows")
    ap.add_argument(
        "--size",
        type=int,
        default=None,
        help="successes (and as many failures) per dataset (default: the standard dataset's)",
    )
    ap.add_argument("--workers", type=int, default=2, help="parallel processes")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "ablation_control.json"))
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    jobs = [
        (k, s, r, args.epochs, args.episodes, args.rows, args.size)
        for r in args.reps
        for k in args.knobs
        for s in args.seeds
    ]
    t0 = time.time()
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        done = list(pool.map(job, jobs))
    print(f"{'representation':40s} {'row':30s} " + " ".join(f"{k:>22s}" for k in args.knobs))
    for rep in args.reps:
        for row in ["probe"] + list(args.rows):
            cells = []
            for k in args.knobs:
                vals = [
                    d["probe"] if row == "probe" else d["rows"][row]["rate"]
                    for d in done
                    if d["knob"] == k and d["representation"] == rep
                ]
                mean = sum(vals) / len(vals)
                cells.append(
                    f"{100 * mean:5.1f} (min {100 * min(vals):5.1f})"
                    if row != "probe"
                    else f"{mean:.3f} (min {min(vals):.3f})"
                )
            print(f"{rep:40s} {row:30s} " + " ".join(f"{c:>22s}" for c in cells))
    print(f"wall time {time.time() - t0:.0f} s")
    atomic_write_text(
        Path(args.out),
        json.dumps(
            {
                "script": "bench/ablation_control.py",
                "args": vars(args),
                "summary": summary(done),
                "runs": done,
                "wall_time_s": time.time() - t0,
            },
            indent=1,
            default=float,
        ),
    )


def summary(runs: list[dict]) -> dict[str, dict[str, str]]:
    """ "representation / row" -> knob -> "mean % (min %)" over seeds (and the probe)."""
    out: dict[str, dict[str, str]] = {}
    for r in runs:
        cells = {"probe": r["probe"], **{row: v["rate"] for row, v in r["rows"].items()}}
        for row, v in cells.items():
            out.setdefault(f"{r['representation']} / {row}", {}).setdefault(r["knob"], []).append(v)
    return {
        k: {
            knob: (
                f"{sum(v) / len(v):.3f} (min {min(v):.3f})"
                if k.endswith("/ probe")
                else f"{100 * sum(v) / len(v):.1f} (min {100 * min(v):.1f})"
            )
            for knob, v in d.items()
        }
        for k, d in out.items()
    }


if __name__ == "__main__":
    main()
