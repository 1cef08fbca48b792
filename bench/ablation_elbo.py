"""Ablation of the later-work helpers of the ELBO (DESIGN §7), one at a time.

Trains `HapticPOMDP` on the training split of one knob of knobs-v2 with each
option switched on alone, and prints the held-out prediction error at 1, 5
and 10 steps, the validation ELBO and the training time. Writes
`bench/results/ablation.json`. Not a test: it asserts nothing.

    python bench/ablation_elbo.py [--knob stirrer] [--epochs 100]
    python bench/ablation_elbo.py --sizes     # latent and hidden sizes, chosen by validation
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from haptic_click import HapticPOMDP, load_standard
from haptic_click.evaluate import prediction_error
from haptic_click.fileio import atomic_write_text
from haptic_click.train import ELBOConfig, train_elbo

VARIANTS = {
    "paper ELBO (none)": ({}, {}),
    "KL annealing (20 epochs)": ({}, {"kl_anneal_epochs": 20}),
    "free nats (3)": ({}, {"free_nats": 3.0}),
    "std floor (0.1)": ({"std_floor": 0.1}, {}),
    "identity-initialised transition": ({"identity_init_transition": True}, {}),
    "overshooting (5 steps)": ({}, {"overshooting": 5}),
    "gradient clipping (10)": ({}, {"grad_clip": 10.0}),
    "free nats + identity init (reproduce)": ({"identity_init_transition": True}, {"free_nats": 3.0}),
    "AdaDelta (the paper's optimiser)": ({}, {"optimizer": "adadelta"}),
}
SIZES = {f"latent {s}, hidden {h}": ({"latent_dim": s, "hidden_dim": h}, {})
         for s in (8, 16, 32) for h in (64, 128)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knob", default="stirrer")
    ap.add_argument("--epochs", type=int, default=100)
    ap.add_argument("--sizes", action="store_true", help="sweep latent_dim x hidden_dim instead")
    args = ap.parse_args()
    variants = SIZES if args.sizes else VARIANTS
    torch.set_num_threads(1)
    data = load_standard("knobs-v2", args.knob)
    train, val = data.split(0.2, seed=0)
    rows = {}
    print(f"{'variant':40s}  h=1     h=5     h=10    val ELBO  time")
    for name, (model_kw, cfg_kw) in variants.items():
        model = HapticPOMDP(data.obs_dim, data.n_actions, seed=0, **model_kw)
        t0 = time.perf_counter()
        hist = train_elbo(model, train, val, ELBOConfig(epochs=args.epochs, patience=None, **cfg_kw), progress=False)
        dt = time.perf_counter() - t0
        err = prediction_error(model, val)
        elbo = hist["val"]["elbo"][-1]
        rows[name] = {"prediction": {str(h): list(v) for h, v in err.items()}, "val_elbo": elbo, "time_s": dt,
                      "model": model_kw, "config": cfg_kw}
        print(f"{name:40s}  " + "  ".join(f"{err[h][0]:.3f}" for h in (1, 5, 10)) + f"   {elbo:7.2f}  {dt:5.1f}s",
              flush=True)
    out = Path(__file__).parent / "results" / ("sizes.json" if args.sizes else "ablation.json")
    atomic_write_text(out, json.dumps({"benchmark": "elbo_sizes" if args.sizes else "elbo_ablation", "knob": args.knob, "epochs": args.epochs,
                                       "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
