"""Ablation of ours' representation: the ELBO's later-work helpers and the decoder, over seeds.

Trains `HapticPOMDP` on the training split of each knob (seed 0: knobs-v2; other seeds:
freshly collected data) with each variant, and prints the held-out prediction error at 1,
5 and 10 steps beside the persistence forecast (`last_frame`: o_hat_{t+h} = o_t) and the
LSTM predictor, the validation ELBO, the "clicked yet" probe of the state (held-out
rotating frames) and the training time. Means over seeds; every run is kept in
`bench/results/ablation.json` (or `sizes.json`). Not a test: it asserts nothing.

    python bench/ablation_elbo.py [--knobs stirrer fan] [--seeds 0 1 2] [--epochs 100]
    python bench/ablation_elbo.py --variants "paper ELBO (none)" "delta decoder"
    python bench/ablation_elbo.py --sizes     # latent and hidden sizes
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

VARIANTS = {
    "paper ELBO (none)": ({}, {}),
    "KL annealing (20 epochs)": ({}, {"kl_anneal_epochs": 20}),
    "free nats (3)": ({}, {"free_nats": 3.0}),
    "std floor (0.1)": ({"std_floor": 0.1}, {}),
    "identity-initialised transition": ({"identity_init_transition": True}, {}),
    "overshooting (5 steps)": ({}, {"overshooting": 5}),
    "gradient clipping (10)": ({}, {"grad_clip": 10.0}),
    "free nats + identity init": ({"identity_init_transition": True}, {"free_nats": 3.0}),
    "AdaDelta (the paper's optimiser)": ({}, {"optimizer": "adadelta"}),
    "delta decoder": ({"observation_mode": "delta"}, {}),
    "free nats + identity init + delta decoder": ({"identity_init_transition": True, "observation_mode": "delta"},
                                                  {"free_nats": 3.0}),
    "free nats + identity init + reward weight 50": ({"identity_init_transition": True},
                                                     {"free_nats": 3.0, "reward_weight": 50.0}),
    "free nats + identity init + delta + latent 32": ({"identity_init_transition": True, "observation_mode": "delta",
                                       "latent_dim": 32}, {"free_nats": 3.0}),
    "ours (reproduce: + delta, frame change, reward weight 50)": (
        {"identity_init_transition": True, "observation_mode": "delta", "recognition_change": True},
        {"free_nats": 3.0, "reward_weight": 50.0}),
}
"""Variants: (HapticPOMDP keyword arguments, ELBOConfig overrides)."""
SIZES = {f"latent {s}, hidden {h}": ({"latent_dim": s, "hidden_dim": h}, {})
         for s in (8, 16, 32) for h in (64, 128)}
REFERENCES = ("last_frame", "lstm")
"""Baseline predictors printed beside the variants."""


def job(args) -> dict:
    knob, seed, name, model_kw, cfg_kw, epochs = args
    import torch

    torch.set_num_threads(1)
    import haptic_click as hc
    from haptic_click.evaluate import prediction_error
    from haptic_click.evaluate.latent import clicked_probe
    from haptic_click.models import LastFramePredictor, LSTMPredictor

    from haptic_click.data.standard import dataset_for_seed

    data = dataset_for_seed(knob, seed)
    train, val = data.split(0.2, seed=seed)
    if name == "last_frame":
        model, hist = LastFramePredictor(data.obs_dim, data.n_actions), None
    else:
        model = (LSTMPredictor(data.obs_dim, data.n_actions, seed=seed) if name == "lstm"
                 else hc.HapticPOMDP(data.obs_dim, data.n_actions, seed=seed, **model_kw))
        t0 = time.perf_counter()
        hist = hc.train_elbo(model, train, val, hc.ELBOConfig(epochs=epochs, patience=None, seed=seed, **cfg_kw),
                             progress=False)
    t = 0.0 if hist is None else time.perf_counter() - t0
    err = prediction_error(model, val)
    elbo = hist["val"]["elbo"][-1] if hist and "elbo" in hist["val"] else None
    return {"knob": knob, "seed": seed, "variant": name, "prediction": {str(h): list(v) for h, v in err.items()},
            "val_elbo": elbo, "probe": clicked_probe(model, train, val, seed=seed), "time_s": t,
            "model": model_kw, "config": cfg_kw}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knobs", nargs="+", default=["stirrer", "speaker", "fan"], help="knobs to run")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="seeds (new data and models)")
    ap.add_argument("--epochs", type=int, default=100, help="training epochs (no early stopping)")
    ap.add_argument("--variants", nargs="+", help="a subset of the variants (default: all)")
    ap.add_argument("--sizes", action="store_true", help="sweep latent_dim x hidden_dim instead")
    ap.add_argument("--workers", type=int, default=2, help="parallel processes")
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    table = SIZES if args.sizes else VARIANTS
    names = args.variants or list(table)
    unknown = set(names) - set(table)
    if unknown:
        raise SystemExit(f"unknown variants {sorted(unknown)}; choose from {list(table)}")
    jobs = [(k, s, n, *((table[n]) if n in table else ({}, {})), args.epochs)
            for n in list(REFERENCES) + names for k in args.knobs for s in args.seeds]
    t0 = time.time()
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        runs = list(pool.map(job, jobs))
    print(f"{'variant':40s} " + " ".join(f"{k + ' 1/5/10, probe':>32s}" for k in args.knobs) + "   time")
    table_rows = {}
    for name in list(REFERENCES) + names:
        cells, times = [], []
        for k in args.knobs:
            rs = [r for r in runs if r["variant"] == name and r["knob"] == k]
            e = [sum(r["prediction"][h][0] for r in rs) / len(rs) for h in ("1", "5", "10")]
            p = sum(r["probe"] for r in rs) / len(rs)
            cells.append(f"{e[0]:.3f} / {e[1]:.3f} / {e[2]:.3f}, {p:.3f}")
            times += [r["time_s"] for r in rs]
        print(f"{name:40s} " + " ".join(f"{c:>32s}" for c in cells) + f"  {sum(times) / len(times):5.1f}s")
        table_rows[name] = cells
    print(f"wall time {time.time() - t0:.0f} s (means over seeds {args.seeds})")
    out = Path(__file__).parent / "results" / ("sizes.json" if args.sizes else "ablation.json")
    summary = {name: {k: cells[i] for i, k in enumerate(args.knobs)} for name, cells in table_rows.items()}
    atomic_write_text(out, json.dumps({"benchmark": "elbo_sizes" if args.sizes else "elbo_ablation",
                                       "script": "bench/ablation_elbo.py", "args": vars(args), "summary": summary,
                                       "runs": runs, "wall_time_s": time.time() - t0}, indent=1, default=float))


if __name__ == "__main__":
    main()
