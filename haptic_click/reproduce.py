"""`haptic-click reproduce`: every row of the paper's Tables I and II on all three knobs.

For each knob: train the representations (ours, LSTM, non-recurrent, and the
chance predictor) on the training split of the data, measure multi-step
prediction on the held-out split, learn Q-functions offline (Algorithm 1;
ours also without exploration), tune the threshold detector on the training
split, fit the blind timer (the best fixed plan) on the training split, then
run every policy closed loop on fresh evaluation episodes, beside the click
oracle (reads the simulator's click: an upper bound, not a policy).
Writes `results.json`, `tables.md` and the checkpoints.
"""
from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .closed_loop import closed_loop
from .data import HapticDataset
from .evaluate import prediction_error
from .fileio import atomic_write_text
from .models import ChancePredictor, HapticPOMDP, LastFramePredictor, LSTMPredictor, NonRecurrent
from .policy import LatentQPolicy, ThresholdPolicy, fit_timer
from .qlearn import QConfig, save_q, train_q
from .sim import ChanceController, ClickOracle, collect
from .sim.seeding import episode_seeds
from .standard import load_standard
from .train import ELBOConfig, save_checkpoint, train_elbo

KNOBS = ("stirrer", "speaker", "fan")
ROWS = ("chance", "timer", "threshold", "non_recurrent", "lstm", "ours_no_explore", "ours", "oracle")
"""Closed-loop rows: blind baselines first, the learned rows, then the oracle (an upper bound)."""
PAPER = {
    "prediction": {"ours": (0.72, 0.79, 0.78), "lstm": (0.33, 1.01, 1.76),
                   "non_recurrent": (1.39, 5.0e5, 3.2e7), "chance": (6.68, 6.68, 6.68)},
    "success": {"chance": (32.0, 38.0, 29.0), "ours": (80.0, 73.3, 86.7)},
    "timing": {"stirrer": (0.18, 0.62), "speaker": (0.54, 1.47), "fan": (-0.41, 0.34)},
}
"""The paper's numbers (Table I left in its own units; success in %; Table II in s)."""


@dataclass
class ReproduceConfig:
    """Settings of `reproduce`."""

    seed: int = 0
    """The one seed: data (0 = the standard knobs-v2), splits, training, evaluation."""
    quick: bool = False
    """Small budgets (<= 3 min on 2 cores), still >= 100 evaluation episodes per cell."""
    knobs: tuple[str, ...] = KNOBS
    """Knobs to run."""
    episodes: int = 200
    """Closed-loop evaluation episodes per cell."""
    elbo: ELBOConfig = field(default_factory=lambda: ELBOConfig(epochs=150, patience=20))
    """Training of the baselines (LSTM, non-recurrent)."""
    ours_free_nats: float = 3.0
    """Free nats of ours' KL terms (a later-work helper, chosen by the ablation; 0 = the paper's ELBO)."""
    ours_identity_init: bool = True
    """Identity-initialised (residual) transition of ours (a later-work helper, chosen by the ablation)."""
    q: QConfig = field(default_factory=QConfig)
    """Algorithm 1."""
    latent_dim: int = 16
    """State size of ours and of the non-recurrent encoder."""
    hidden_dim: int = 128
    """Hidden width of the networks (LSTMs included)."""
    val_fraction: float = 0.2
    """Held-out share of the sequences (prediction error, early stopping)."""
    workers: int = 2
    """Knobs run in parallel processes (one torch thread each); results do not depend on it."""

    @classmethod
    def preset(cls, quick: bool, seed: int = 0, **overrides) -> "ReproduceConfig":
        """The full or the `--quick` budget."""
        if quick:
            base = cls(seed=seed, quick=True, episodes=100,
                       elbo=ELBOConfig(epochs=40, patience=None, seed=seed),
                       q=QConfig(iterations=100, seed=seed))
        else:
            base = cls(seed=seed, elbo=ELBOConfig(epochs=150, patience=20, seed=seed), q=QConfig(seed=seed))
        return dataclasses.replace(base, **overrides)


def _data(knob: str, seed: int) -> HapticDataset:
    if seed == 0:
        return load_standard(knob=knob)
    return collect(knob, 100, 100, seed=seed, progress=False)


def _versions() -> dict[str, str]:
    import gymnasium
    import sklearn
    import torch

    from . import __version__
    return {"haptic_click": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__, "scikit-learn": sklearn.__version__}


def run_knob(knob: str, cfg: ReproduceConfig, out: Path, progress: bool = True) -> dict[str, Any]:
    """Every row for one knob; checkpoints go to `out/<knob>/`."""
    data = _data(knob, cfg.seed)
    train, val = data.split(cfg.val_fraction, seed=cfg.seed)
    d, a = data.obs_dim, data.n_actions
    models = {
        "ours": HapticPOMDP(d, a, latent_dim=cfg.latent_dim, hidden_dim=cfg.hidden_dim,
                            identity_init_transition=cfg.ours_identity_init, seed=cfg.seed),
        "lstm": LSTMPredictor(d, a, hidden_dim=cfg.hidden_dim, seed=cfg.seed),
        "non_recurrent": NonRecurrent(d, a, latent_dim=cfg.latent_dim, hidden_dim=cfg.hidden_dim, seed=cfg.seed),
        "chance": ChancePredictor(d, a, seed=cfg.seed),
        "last_frame": LastFramePredictor(d, a),
    }
    res: dict[str, Any] = {"prediction": {}, "success": {}, "timing": {}, "history": {}}
    ours_cfg = dataclasses.replace(cfg.elbo, free_nats=cfg.ours_free_nats)
    for name, model in models.items():
        hist = train_elbo(model, train, val, ours_cfg if name == "ours" else cfg.elbo, progress=progress)
        res["history"][name] = {"train_loss": hist["train"].get("loss", []), "val_loss": hist["val"].get("loss", [])}
        err = prediction_error(model, val)
        res["prediction"][name] = {str(h): [float(m), float(s)] for h, (m, s) in err.items()}
        if name not in ("chance", "last_frame"):
            save_checkpoint(model, out / knob / f"{name}.pt", overwrite=True)
    policies: dict[str, Any] = {
        "chance": ChanceController(knob, episode_seeds(cfg.seed, "controller", 0, 1)[0]),
        "threshold": ThresholdPolicy.fit(train),
        "timer": fit_timer(train),
    }
    for row, (name, explore) in {"non_recurrent": ("non_recurrent", True), "lstm": ("lstm", True),
                                 "ours_no_explore": ("ours", False), "ours": ("ours", True)}.items():
        q, _ = train_q(models[name], train, explore=explore, config=cfg.q, progress=progress)
        save_q(q, out / knob / f"q_{row}.pt", overwrite=True)
        policies[row] = LatentQPolicy(models[name], q, name=row)
    runs = {row: closed_loop(policies[row], knob, cfg.episodes, seed=cfg.seed) for row in ROWS if row != "oracle"}
    runs["oracle"] = best_oracle(knob, cfg.episodes, cfg.seed, hold=policies["timer"].hold)
    for row in ROWS:
        r = runs[row]
        res["success"][row] = {"rate": r["rate"], "ci95": r["ci95"], "episodes": r["episodes"],
                               "failures": r["failures"], **({"k": r["k"]} if "k" in r else {})}
        res["timing"][row] = r["timing"]
    res["timer_plan"] = [int(policies["timer"].hold), int(policies["timer"].rotate)]
    return res


def best_oracle(knob: str, episodes: int, seed: int, hold: int, delays=(0, 1, 2, 3)) -> dict[str, Any]:
    """The click oracle with the best delay k in `delays` on the evaluation episodes (an upper bound)."""
    best = None
    for k in delays:
        r = closed_loop(ClickOracle(k, hold=int(hold)), knob, episodes, seed=seed)
        if best is None or r["rate"] > best["rate"]:
            best = {**r, "k": k}
    return best


def _run_knob_worker(job) -> dict[str, Any]:
    """One knob in a worker process: one torch thread (small models; 2 cores)."""
    import torch

    knob, cfg, out, *rest = job
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return run_knob(knob, cfg, out, progress=bool(rest and rest[0]))
    finally:
        torch.set_num_threads(threads)


def reproduce(cfg: ReproduceConfig, out: str | os.PathLike, force: bool = False,
              progress: bool = True) -> dict[str, Any]:
    """Run everything and write `results.json` and `tables.md` into `out`.

    Raises:
        FileExistsError: `out/results.json` exists and `force` is False.
    """
    out = Path(out)
    if (out / "results.json").exists() and not force:
        raise FileExistsError(f"{out / 'results.json'} exists; pass --force to overwrite")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    results: dict[str, Any] = {"prediction": {}, "success": {}, "timing": {}, "timing_by_row": {},
                               "histories": {}}
    if cfg.workers > 1 and len(cfg.knobs) > 1:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(cfg.workers, len(cfg.knobs)), mp_context=ctx) as pool:
            done = list(pool.map(_run_knob_worker, [(k, cfg, out) for k in cfg.knobs]))
    else:
        done = [_run_knob_worker((k, cfg, out, progress)) for k in cfg.knobs]
    for knob, r in zip(cfg.knobs, done):
        results["prediction"][knob] = r["prediction"]
        results["success"][knob] = r["success"]
        results["timing"][knob] = r["timing"]["ours"]
        results["timing_by_row"][knob] = r["timing"]
        results["histories"][knob] = r["history"]
    results["config"] = dataclasses.asdict(cfg)
    results["versions"] = _versions()
    results["wall_time_s"] = time.time() - t0
    atomic_write_text(out / "results.json", json.dumps(results, indent=1, default=float))
    atomic_write_text(out / "tables.md", tables_markdown(results))
    return results


def _fmt(x, pct=False):
    if x is None:
        return "–"
    return f"{100 * x:.1f}" if pct else (f"{x:.3g}" if abs(x) < 1e4 else f"{x:.1e}")


def tables_markdown(results: dict[str, Any]) -> str:
    """Tables I and II beside the paper's numbers, the configuration and versions."""
    knobs = list(results["prediction"])
    lines = ["# Reproduction of Tables I and II", "",
             f"Wall time: {results['wall_time_s']:.0f} s. Seed {results['config']['seed']}, "
             f"quick={results['config']['quick']}.", "",
             "## Table I (left): multi-step haptic prediction error (L2 over 44 values, held-out sequences)", "",
             "| knob | model | 1 step | 5 steps | 10 steps | paper 1 / 5 / 10 |", "|---|---|---|---|---|---|"]
    for knob in knobs:
        for m, v in results["prediction"][knob].items():
            p = PAPER["prediction"].get(m, (None,) * 3)
            lines.append(f"| {knob} | {m} | " + " | ".join(f"{_fmt(v[h][0])} ± {_fmt(v[h][1])}" for h in ("1", "5", "10"))
                         + " | " + " / ".join(_fmt(x) for x in p) + " |")
    lines += ["", "The paper's units differ (its own normalisation); compare the shapes across horizons.", "",
              "## Table I (right): closed-loop success rate, % (95 % Wilson interval)", "",
              "| row | " + " | ".join(knobs) + " | paper (" + " / ".join(KNOBS) + ") |",
              "|---|" + "---|" * len(knobs) + "---|"]
    for row in ROWS:
        cells = []
        for knob in knobs:
            s = results["success"][knob][row]
            cells.append(f"{_fmt(s['rate'], True)} [{_fmt(s['ci95'][0], True)}, {_fmt(s['ci95'][1], True)}] "
                         f"(n={s['episodes']})")
        paper = " / ".join(_fmt(x) for x in PAPER["success"].get(row, (None,) * 3))
        lines.append(f"| {row} | " + " | ".join(cells) + f" | {paper} |")
    lines += ["", "## Table II: stop time minus click time on successes, s (mean ± std)", "",
              "| row | " + " | ".join(knobs) + " |", "|---|" + "---|" * len(knobs)]
    for row in ROWS:
        cells = []
        for knob in knobs:
            t = results["timing_by_row"][knob][row]
            cells.append("–" if t["mean_s"] is None else f"{t['mean_s']:.2f} ± {t['std_s']:.2f} (n={t['n']})")
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    lines.append("| paper (ours) | " + " | ".join(f"{m:.2f} ± {s:.2f}" for m, s in
                                                (PAPER["timing"][k] for k in knobs)) + " |")
    lines += ["", "## Failure reasons (closed loop)", "", "| knob | row | failures |", "|---|---|---|"]
    for knob in knobs:
        for row in ROWS:
            f = results["success"][knob][row]["failures"]
            lines.append(f"| {knob} | {row} | " + (", ".join(f"{k} {v}" for k, v in f.items()) or "none") + " |")
    lines += ["", "## Configuration", "", "```json", json.dumps(results["config"], indent=1, default=str), "```",
              "", "## Versions", "", "```json", json.dumps(results["versions"], indent=1), "```", ""]
    return "\n".join(lines)
