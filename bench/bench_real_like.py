"""Ours on real-like tactile recordings of another width, at a real budget, beside persistence.

The recordings come from the test suite's generator (`tests/real_like.py`: steps at contact,
plateaus between sensor updates, per-channel gains a decade apart), built with
`HapticDataset.from_arrays` and z-scored on the training split, as a user would. Prints the
held-out L2 error at 1 / 5 / 10 steps of `last_frame`, `lstm`, today's `ours` and ours with
the prediction helpers (`ReproduceConfig` fields), means over seeds, and saves every run to
`bench/results/real_like_<channels>[_continuous].json`. Not a test: it asserts nothing.

Beside them, at one step, a reference that is not learned: the update-aware linear predictor
(`update_aware_linear`). It is told which steps the sensor updates on, holds the frame on the
others (exact there), and on an update adds a least-squares combination (fitted on the training
split) of the last `K` updates' readings. What it gains over persistence is about what any
predictor can gain at one step on these data.

    python bench/bench_real_like.py [--seeds 0 1 2] [--epochs 100] [--channels 48 --continuous]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

_C0 = dict(
    ours_decoder_reads_frame=True, ours_persistence_init=True, ours_overshooting=5, ours_overshooting_target="frame"
)
HELPERS = {
    "ours (today)": ({}, {}, {}),
    "ours + reads o_t-1 + persistence init + frame overshooting 5": (_C0, {}, {}),
    "  + Laplace decoder + change gate + L2 frame overshooting": (
        _C0,
        {"observation_noise": "laplace", "change_gate": True},
        {"overshooting_loss": "l2"},
    ),
}
"""Rows of ours: (ReproduceConfig overrides, HapticPOMDP options, ELBOConfig options) -- the last two
have no ReproduceConfig field yet."""


def run(channels: int, continuous: bool, seed: int, epochs: int, hidden: int) -> dict:
    import torch

    torch.set_num_threads(1)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from real_like import real_like

    import haptic_click as hc
    from haptic_click.evaluate import prediction_error
    from haptic_click.models import LastFramePredictor, LSTMPredictor
    from haptic_click.data.normalise import ZScore
    from haptic_click.reproduce import ReproduceConfig

    data = real_like(60, channels, continuous, seed=seed)
    train, val = data.split(0.2, seed=seed)
    norm = ZScore().fit(train)
    train, val = norm(train), norm(val)
    d, a, c = data.obs_dim, data.n_actions, {"continuous_actions": continuous}
    rows = {
        "last_frame": (LastFramePredictor(d, a, **c), None),
        "lstm": (LSTMPredictor(d, a, hidden_dim=hidden, seed=seed, **c), None),
    }
    for name, (over, model_kw, elbo_kw) in HELPERS.items():
        cfg = ReproduceConfig(hidden_dim=hidden, elbo=hc.ELBOConfig(epochs=epochs, patience=15), **over)
        model = hc.HapticPOMDP(**{**cfg.ours_model(d, a, seed, **c).config, **model_kw})
        rows[name] = (model, dataclasses.replace(cfg.ours_elbo(seed), **elbo_kw))
    out = {"update-aware linear (1 step only)": {"prediction": {"1": update_aware_linear(train, val)}}}
    for name, (model, elbo) in rows.items():
        t0 = time.perf_counter()
        if name != "last_frame":
            elbo = elbo or dataclasses.replace(hc.ELBOConfig(epochs=epochs, patience=15), seed=seed)
            hc.train_elbo(model, train, val, elbo, progress=False)
        err = prediction_error(model, val)
        out[name] = {"prediction": {str(h): m for h, (m, _) in err.items()}, "time_s": time.perf_counter() - t0}
    return out


def update_aware_linear(train, val, k: int = 8) -> float:
    """Held-out 1-step L2 error of the update-aware linear predictor (normalised datasets; see above).

    An update is a step whose frame differs from the one before. On the first `k` updates of a
    sequence (too little history) and on every other step the prediction is the last frame.
    """
    import numpy as np

    def rows(o):  # (the update step t + 1, [D, k] the last k updates' readings minus the frame at t)
        ups = [0] + (np.flatnonzero(np.abs(np.diff(o, axis=0)).max(1) > 0) + 1).tolist()
        return {
            ups[j]: np.stack([o[ups[j - 1 - i]] - o[ups[j - 1]] for i in range(1, k + 1)], 1)
            for j in range(k + 1, len(ups))
        }

    def frames(ds):
        return [ds.obs[i, : ds.lengths[i]].astype(np.float64) for i in range(len(ds))]

    x, y = [], []
    for o in frames(train):
        for t1, f in rows(o).items():
            x.append(f), y.append(o[t1] - o[t1 - 1])
    coef = np.linalg.lstsq(np.concatenate(x), np.concatenate(y), rcond=None)[0]
    errors = []
    for o in frames(val):
        r = rows(o)
        for t in range(len(o) - 1):
            pred = o[t] + r[t + 1] @ coef if t + 1 in r else o[t]
            errors.append(np.linalg.norm(o[t + 1] - pred))
    return float(np.mean(errors))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--epochs", type=int, default=100)
    ap.add_argument("--hidden", type=int, default=128)
    ap.add_argument("--channels", type=int, default=48)
    ap.add_argument("--continuous", action="store_true", help="continuous actions (default: 3 phases)")
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    t0 = time.time()
    runs = {s: run(args.channels, args.continuous, s, args.epochs, args.hidden) for s in args.seeds}
    names = list(runs[args.seeds[0]])
    print(
        f"real-like, {args.channels} channels, {'continuous' if args.continuous else '3-phase'} actions, "
        f"60 recordings, held-out L2 at 1 / 5 / 10 steps, means over seeds {args.seeds}"
    )
    summary = {}
    for name in names:
        hs = [h for h in ("1", "5", "10") if h in runs[args.seeds[0]][name]["prediction"]]
        e = [sum(runs[s][name]["prediction"][h] for s in args.seeds) / len(args.seeds) for h in hs]
        summary[name] = e
        print(f"  {name:62s} " + " / ".join(f"{v:6.3f}" for v in e))
    print(f"wall time {time.time() - t0:.0f} s")
    tag = f"real_like_{args.channels}{'_continuous' if args.continuous else ''}.json"
    atomic_write_text(
        Path(__file__).parent / "results" / tag,
        json.dumps(
            {
                "benchmark": "real_like",
                "script": "bench/bench_real_like.py",
                "args": vars(args),
                "summary": summary,
                "runs": runs,
                "wall_time_s": time.time() - t0,
            },
            indent=1,
            default=float,
        ),
    )


if __name__ == "__main__":
    main()
