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
    python bench/ablation_elbo.py --out ablation_pred.json --append --epochs 40 --variants "C0 + Laplace decoder"
    python bench/ablation_elbo.py --out ablation_pred3.json --epochs 40 --lr 3e-3   # reproduce's ELBO step

``--append`` keeps the runs already in the results file and runs only the missing
(knob, seed, variant, epochs) jobs, so a sweep can grow over sessions. "C0" is the best
configuration of the previous session (decoder reads o_{t-1}, persistence init, frame
overshooting 5 on top of ours); `bench/results/ablation_pred.json` holds those rows.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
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
    "free nats + identity init + delta decoder": (
        {"identity_init_transition": True, "observation_mode": "delta"},
        {"free_nats": 3.0},
    ),
    "free nats + identity init + reward weight 50": (
        {"identity_init_transition": True},
        {"free_nats": 3.0, "reward_weight": 50.0},
    ),
    "free nats + identity init + delta + latent 32": (
        {"identity_init_transition": True, "observation_mode": "delta", "latent_dim": 32},
        {"free_nats": 3.0},
    ),
    "ours (reproduce: + delta, frame change, reward weight 50)": (
        {"identity_init_transition": True, "observation_mode": "delta", "recognition_change": True},
        {"free_nats": 3.0, "reward_weight": 50.0},
    ),
}
_OURS = (
    {"identity_init_transition": True, "observation_mode": "delta", "recognition_change": True},
    {"free_nats": 3.0, "reward_weight": 50.0},
)
_READS = {"decoder_reads_frame": True, "persistence_init": True}
_FRAME5 = {"overshooting": 5, "overshooting_target": "frame"}
VARIANTS.update(
    {
        "ours + free nats 0": (_OURS[0], {**_OURS[1], "free_nats": 0.0}),
        "ours + KL balance 0.8": (_OURS[0], {**_OURS[1], "kl_balance": 0.8}),
        "ours + frame overshooting 10 (std with gradient)": (
            _OURS[0],
            {**_OURS[1], "overshooting": 10, "overshooting_target": "frame"},
        ),
        "ours + decoder reads o_t-1": ({**_OURS[0], "decoder_reads_frame": True}, _OURS[1]),
        "ours + decoder reads o_t-1 + free nats 0": (
            {**_OURS[0], "decoder_reads_frame": True},
            {**_OURS[1], "free_nats": 0.0},
        ),
        "ours + reads o_t-1 + persistence init + frame overshooting 5": (
            {**_OURS[0], **_READS},
            {**_OURS[1], **_FRAME5},
        ),
        "ours + reads o_t-1 + persistence init + L2 frame overshooting 5": (
            {**_OURS[0], **_READS},
            {**_OURS[1], **_FRAME5, "overshooting_loss": "l2"},
        ),
    }
)
_C0 = ({**_OURS[0], **_READS}, {**_OURS[1], **_FRAME5})
"""The best configuration of the last session (reads o_t-1, persistence init, frame overshooting 5)."""
_BAL = {**_C0[1], "kl_balance": 0.8}
VARIANTS.update(
    {
        "C0 + KL balance 0.8": (_C0[0], _BAL),
        "C0 + KL balance 0.8 + L2 frame overshooting 10": (
            _C0[0],
            {**_BAL, "overshooting": 10, "overshooting_loss": "l2"},
        ),
        "C0 + KL balance 0.8 + Laplace decoder": ({**_C0[0], "observation_noise": "laplace"}, _BAL),
        "C0 + KL balance 0.8 + reward weight 200": (_C0[0], {**_BAL, "reward_weight": 200.0}),
        "C0 + Laplace decoder": ({**_C0[0], "observation_noise": "laplace"}, _C0[1]),
        "C0 + L2 frame overshooting 10": (_C0[0], {**_C0[1], "overshooting": 10, "overshooting_loss": "l2"}),
        "C0 + reward weight 200": (_C0[0], {**_C0[1], "reward_weight": 200.0}),
        **{
            f"C0 + L2 frame overshooting 10 from {n} starts": (
                _C0[0],
                {**_C0[1], "overshooting": 10, "overshooting_loss": "l2", "overshooting_starts": n},
            )
            for n in (8, 16)
        },
        "ours + cosine step": (_OURS[0], {**_OURS[1], "lr_schedule": "cosine"}),
        "C0 + L2 frame overshooting 10 from 8 starts + cosine step": (
            _C0[0],
            {
                **_C0[1],
                "overshooting": 10,
                "overshooting_loss": "l2",
                "overshooting_starts": 8,
                "lr_schedule": "cosine",
            },
        ),
        "C0 + Laplace + change gate": ({**_C0[0], "observation_noise": "laplace", "change_gate": True}, _C0[1]),
        "C0 + Laplace + change gate + L2 frame overshooting 5": (
            {**_C0[0], "observation_noise": "laplace", "change_gate": True},
            {**_C0[1], "overshooting_loss": "l2"},
        ),
    }
)
"""Variants: (HapticPOMDP keyword arguments, ELBOConfig overrides); "C0" = the last session's best."""
SIZES = {f"latent {s}, hidden {h}": ({"latent_dim": s, "hidden_dim": h}, {}) for s in (8, 16, 32) for h in (64, 128)}
REFERENCES = ("last_frame", "lstm")
"""Baseline predictors printed beside the variants."""


def rollout_diagnostics(model, data, horizons=(1, 5, 10)) -> dict:
    """Why a latent model's k-step prediction drifts: per horizon, on held-out `data`.

    ``err_model`` / ``err_zero``: L2 error of the model's rollout and of "no change"
    (persistence); ``pred_change`` / ``true_change``: mean norm of the predicted and of the
    recorded change ``o_{t+k} - o_t``; ``shrink``: the least-squares scale of the predicted
    change against the recorded one (1 = right size, < 1 = too large); ``cos``: their mean
    cosine; ``gap``: ``||f_mu^k(mu_t) - mu_{t+k}||`` in posterior stds (the prior rolled k
    steps vs the posterior that saw the frames).
    """
    import torch

    from haptic_click.models.base import batch_mask, future_actions

    b = next(iter(data.batches(len(data), shuffle=False)))
    obs, act, mask = b["obs"].float(), b["actions"], batch_mask(b)
    out = {}
    with torch.no_grad():
        mu, sd = model.encode(obs, act)
        n, t, s = mu.shape
        ahead = future_actions(model.action_tensor(act), max(horizons)).flatten(0, 1)
        z, base = mu.reshape(n * t, s), obs.reshape(n * t, -1)
        preds = model.predict(obs, act, horizons)
        for k in range(1, max(horizons) + 1):
            z = model.step(z, ahead[:, k - 1])
            if k not in horizons:
                continue
            v = mask[:, k:].reshape(-1)

            def cut(x, k=k, v=v):
                return x.reshape(n, t, -1)[:, : t - k].reshape(-1, x.shape[-1])[v]

            o0, tgt, pred = cut(base), obs[:, k:].reshape(-1, obs.shape[-1])[v], cut(preds[k].reshape(n * t, -1))
            pc, tc = pred - o0, tgt - o0
            gap = ((cut(z) - mu[:, k:].reshape(-1, s)[v]) / sd[:, k:].reshape(-1, s)[v]).norm(dim=-1)
            out[str(k)] = {
                "err_model": float((pred - tgt).norm(dim=-1).mean()),
                "err_zero": float(tc.norm(dim=-1).mean()),
                "pred_change": float(pc.norm(dim=-1).mean()),
                "true_change": float(tc.norm(dim=-1).mean()),
                "shrink": float((pc * tc).sum() / (pc * pc).sum().clamp(min=1e-12)),
                "cos": float(torch.nn.functional.cosine_similarity(pc, tc, dim=-1).mean()),
                "gap": float(gap.mean()),
            }
    return out


def job(args) -> dict:
    knob, seed, name, model_kw, cfg_kw, epochs, lr = args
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
        model = (
            LSTMPredictor(data.obs_dim, data.n_actions, seed=seed)
            if name == "lstm"
            else hc.HapticPOMDP(data.obs_dim, data.n_actions, seed=seed, **model_kw)
        )
        t0 = time.perf_counter()
        hist = hc.train_elbo(
            model, train, val, hc.ELBOConfig(epochs=epochs, patience=None, seed=seed, lr=lr, **cfg_kw), progress=False
        )
    t = 0.0 if hist is None else time.perf_counter() - t0
    err = prediction_error(model, val)
    elbo = hist["val"]["elbo"][-1] if hist and "elbo" in hist["val"] else None
    diag = rollout_diagnostics(model, val) if isinstance(model, hc.HapticPOMDP) else None
    return {
        "knob": knob,
        "seed": seed,
        "variant": name,
        "prediction": {str(h): list(v) for h, v in err.items()},
        "val_elbo": elbo,
        "probe": clicked_probe(model, train, val, seed=seed),
        "time_s": t,
        "model": model_kw,
        "config": cfg_kw,
        "epochs": epochs,
        "lr": lr,
        "diagnostics": diag,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knobs", nargs="+", default=["stirrer", "speaker", "fan"], help="knobs to run")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="seeds (new data and models)")
    ap.add_argument("--epochs", type=int, default=100, help="training epochs (no early stopping)")
    ap.add_argument("--lr", type=float, default=None, help="Adam's step (default: ELBOConfig's, 1e-3)")
    ap.add_argument("--variants", nargs="+", help="a subset of the variants (default: all)")
    ap.add_argument("--sizes", action="store_true", help="sweep latent_dim x hidden_dim instead")
    ap.add_argument("--workers", type=int, default=2, help="parallel processes")
    ap.add_argument("--out", default=None, help="results file name in bench/results (default ablation.json)")
    ap.add_argument(
        "--append", action="store_true", help="keep the runs already in the results file and skip those jobs"
    )
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    table = SIZES if args.sizes else VARIANTS
    names = args.variants or list(table)
    unknown = set(names) - set(table)
    if unknown:
        raise SystemExit(f"unknown variants {sorted(unknown)}; choose from {list(table)}")
    # seed by seed, so that a run cut short still has every row for its first seeds
    jobs = [
        (k, s, n, *((table[n]) if n in table else ({}, {})), args.epochs, args.lr)
        for s in args.seeds
        for k in args.knobs
        for n in list(REFERENCES) + names
    ]
    out = Path(__file__).parent / "results" / (args.out or ("sizes.json" if args.sizes else "ablation.json"))
    t0 = time.time()
    runs: list[dict] = []
    if args.append and out.exists():
        old = json.loads(out.read_text())
        for r in old["runs"]:
            r.setdefault("epochs", old["args"]["epochs"])
            r.setdefault("lr", None)
        runs = old["runs"]
        done = {(r["knob"], r["seed"], r["variant"], r["epochs"], r["lr"]) for r in runs}
        jobs = [j for j in jobs if (j[0], j[1], j[2], j[-2], j[-1]) not in done]
    names = list(dict.fromkeys(names + [r["variant"] for r in runs if r["variant"] not in REFERENCES]))
    n_jobs = len(runs) + len(jobs)

    def save(partial: bool) -> dict:
        summary = summarise(runs, list(REFERENCES) + names, args.knobs)
        atomic_write_text(
            out,
            json.dumps(
                {
                    "benchmark": "elbo_sizes" if args.sizes else "elbo_ablation",
                    "script": "bench/ablation_elbo.py",
                    "args": vars(args),
                    "summary": summary,
                    "partial": partial,
                    "runs": runs,
                    "wall_time_s": time.time() - t0,
                },
                indent=1,
                default=float,
            ),
        )
        return summary

    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for fut in as_completed([pool.submit(job, j) for j in jobs]):
            runs.append(fut.result())
            save(partial=len(runs) < n_jobs)
    summary = save(partial=False)
    print(f"{'variant':40s} " + " ".join(f"{k + ' 1/5/10, probe':>32s}" for k in args.knobs) + "   time")
    for name, cells in summary.items():
        variant, _, lr = name.partition(" @ lr ")
        times = [r["time_s"] for r in runs if r["variant"] == variant and r["lr"] == (float(lr) if lr else None)]
        print(
            f"{name:40s} "
            + " ".join(f"{cells.get(k, '-'):>32s}" for k in args.knobs)
            + f"  {sum(times) / max(len(times), 1):5.1f}s"
        )
    print(f"wall time {time.time() - t0:.0f} s (means over seeds {args.seeds})")


def summarise(runs: list[dict], names: list[str], knobs: list[str]) -> dict:
    """``{variant: {knob: "e1 / e5 / e10, probe (n seeds)"}}``: means over the runs there are
    (a variant trained at another Adam step than the default is its own row, "name @ lr x")."""
    summary = {}
    rows = dict.fromkeys((n, r.get("lr")) for n in names for r in runs if r["variant"] == n)
    for name, lr in rows:
        cells = {}
        for k in knobs:
            rs = [r for r in runs if r["variant"] == name and r.get("lr") == lr and r["knob"] == k]
            if not rs:
                continue
            e = [sum(r["prediction"][h][0] for r in rs) / len(rs) for h in ("1", "5", "10")]
            p = sum(r["probe"] for r in rs) / len(rs)
            cells[k] = f"{e[0]:.3f} / {e[1]:.3f} / {e[2]:.3f}, {p:.3f} ({len(rs)} seeds)"
        summary[name if lr is None else f"{name} @ lr {lr:g}"] = cells
    return summary


if __name__ == "__main__":
    main()
