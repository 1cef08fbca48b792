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
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..store.checkpoint import load_checkpoint, load_q, save_checkpoint, save_q
from ..control.closed_loop import closed_loop
from ..evaluate.prediction import prediction_error
from ..store.fileio import atomic_write_text, output_folder, sha256_file
from ..evaluate.latent import clicked_probe
from ..models import (
    ChancePredictor,
    HapticPOMDP,
    LastFramePredictor,
    LSTMPredictor,
    NonRecurrent,
)
from ..control.policy import LatentQPolicy, ThresholdPolicy, fit_timer, plan_hold_steps
from ..learn.qlearn import QConfig, train_q
from ..store.runs import RunError, versions
from .. import sim
from ..sim import ChanceController, ClickOracle
from ..sim.seeding import episode_seeds
from ..data.standard import dataset_for_seed
from ..sim.stats import wilson_interval
from ..learn.train import ELBOConfig, train_elbo

KNOBS = tuple(sim.KNOBS)
ROWS = ("chance", "timer", "threshold", "non_recurrent", "lstm", "ours_paper", "ours_no_explore", "ours", "oracle")
"""Closed-loop rows: blind baselines first, the learned rows, then the oracle (an upper bound)."""
PROBED = ("ours", "ours_paper", "lstm", "non_recurrent", "last_frame")
"""Representations whose "clicked yet" probe is reported (`last_frame`: the raw frame)."""
POLICIES = "policies.json"
"""Per knob and seed: the learned rows' files with their digests (written last)."""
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

    seeds: tuple[int, ...] = (0, 1, 2)
    """One run per seed: new data (0 = the standard knobs-v2, others freshly collected), splits,
    models and evaluation episodes. Tables report the mean, std and minimum across seeds."""
    quick: bool = False
    """Small budgets (<= 3 min on 2 cores), still >= 100 evaluation episodes per cell."""
    knobs: tuple[str, ...] = KNOBS
    """Knobs to run."""
    episodes: int = 200
    """Closed-loop evaluation episodes per cell and seed."""
    elbo: ELBOConfig = field(default_factory=lambda: ELBOConfig(epochs=100, patience=15))
    """Training of the representations (ours adds the `ours_*` helpers; `ours_paper` uses it as is)."""
    ours_free_nats: float = 3.0
    """Free nats of ours' KL terms (a later-work helper, chosen by the ablation; 0 = the paper's ELBO)."""
    ours_identity_init: bool = True
    """Identity-initialised (residual) transition of ours (a later-work helper, chosen by the ablation)."""
    ours_reward_weight: float = 50.0
    """Weight of ours' reward log-likelihood (1 = the ELBO): the labels are the only signal of
    whether the click has happened, and 44 observation terms outweigh one reward term."""
    ours_observation_mode: str = "delta"
    """Ours' decoder: "delta" explains the change of the frame (persistence is its zero), "absolute"
    the frame itself (the paper)."""
    ours_recognition_change: bool = True
    """Ours' recognition LSTM also reads the change of the frame o_t - o_{t-1} (the paper: o_t only)."""
    q: QConfig = field(default_factory=lambda: QConfig(gamma=0.98, ensemble=5))
    """Q-learning of ours and of the learned baselines (`ours_no_explore`: the same, without
    exploration): Algorithm 1 with gamma 0.98 (chosen by `bench/ablation_control.py`: 0.9 makes
    "stop now" and "stop one step later" nearly equal in value), five Q-networks averaged (one
    network's success swings by tens of points with its seed: 46.5-99.5 % on one fan run)."""
    q_paper: QConfig = field(default_factory=QConfig)
    """Q-learning of `ours_paper`: the paper's Algorithm 1 as written."""
    fixed_hold: bool = True
    """Learned policies (not `ours_paper`) hold for the recorded plans' median hold, then Q
    decides only when to stop (the decision the paper learns); False lets Q pick every phase."""
    latent_dim: int = 16
    """State size of ours and of the non-recurrent encoder."""
    hidden_dim: int = 128
    """Hidden width of the networks (LSTMs included)."""
    val_fraction: float = 0.2
    """Held-out share of the sequences (prediction error, early stopping, the probe)."""
    workers: int = 3
    """(knob, seed) jobs run in parallel processes (one torch thread each); results do not depend on it.
    Three on two cores finish the quick run's three knobs together (two would leave one knob for last)."""

    def ours_model(self, obs_dim: int, n_actions: int, seed: int, continuous_actions: bool = False) -> HapticPOMDP:
        """The `ours` representation of these settings, untrained (phases, or continuous actions of width A)."""
        return HapticPOMDP(obs_dim, n_actions, latent_dim=self.latent_dim, hidden_dim=self.hidden_dim,
                           identity_init_transition=self.ours_identity_init,
                           observation_mode=self.ours_observation_mode,
                           recognition_change=self.ours_recognition_change, seed=seed,
                           continuous_actions=continuous_actions)

    def ours_elbo(self, seed: int) -> ELBOConfig:
        """The ELBO training of `ours`: `elbo` with ours' free nats and reward weight."""
        return dataclasses.replace(self.elbo, seed=seed, free_nats=self.ours_free_nats,
                                   reward_weight=self.ours_reward_weight)

    @classmethod
    def preset(cls, quick: bool, seeds: tuple[int, ...] | None = None, **overrides) -> "ReproduceConfig":
        """The full (3 seeds) or the `--quick` (seed 0) budget."""
        if quick:
            base = cls(seeds=(0,), quick=True, episodes=100, elbo=ELBOConfig(epochs=40, patience=None),
                       # one Q-network per row: the quick budget (5 would take ~2.5x longer)
                       q=QConfig(iterations=100, gamma=0.98), q_paper=QConfig(iterations=100))
        else:
            base = cls()
        if seeds is not None:
            base = dataclasses.replace(base, seeds=tuple(seeds))
        return dataclasses.replace(base, **overrides)


def build_models(cfg: ReproduceConfig, obs_dim: int, n_actions: int, seed: int,
                 continuous_actions: bool = False) -> dict[str, Any]:
    """Step 1 of `run_knob`: every representation of Table I, untrained, by row name.

    ``continuous_actions`` builds them for action vectors of width ``n_actions`` (your own
    recordings, ``haptic-click train``); the knobs' phases leave it False.
    """
    d, a, c = obs_dim, n_actions, {"continuous_actions": continuous_actions}
    return {
        "ours": cfg.ours_model(d, a, seed, **c),
        "ours_paper": HapticPOMDP(d, a, latent_dim=cfg.latent_dim, hidden_dim=cfg.hidden_dim, seed=seed, **c),
        "lstm": LSTMPredictor(d, a, hidden_dim=cfg.hidden_dim, seed=seed, **c),
        "non_recurrent": NonRecurrent(d, a, latent_dim=cfg.latent_dim, hidden_dim=cfg.hidden_dim, seed=seed, **c),
        "chance": ChancePredictor(d, a, seed=seed, **c),
        "last_frame": LastFramePredictor(d, a, **c),
    }


def train_models(models: dict[str, Any], train, val, cfg: ReproduceConfig, seed: int, folder: Path | None = None,
                 progress: bool = True) -> dict[str, Any]:
    """Step 2: train every model (in place), score its prediction error and its "clicked yet" probe.

    Args:
        models: from `build_models`.
        train, val: the knob's training and held-out sequences.
        folder: where the learned models' checkpoints go (``<row>.pt``); None = nowhere.

    Returns:
        ``{"prediction": ..., "history": ..., "probe": ...}`` as in ``results.json``.
    """
    res: dict[str, Any] = {"prediction": {}, "history": {}, "probe": {}}
    base = dataclasses.replace(cfg.elbo, seed=seed)
    for name, model in models.items():
        hist = train_elbo(model, train, val, cfg.ours_elbo(seed) if name == "ours" else base, progress=progress)
        res["history"][name] = {"train_loss": hist["train"].get("loss", []), "val_loss": hist["val"].get("loss", [])}
        err = prediction_error(model, val)
        res["prediction"][name] = {str(h): [float(m), float(s)] for h, (m, s) in err.items()}
        if folder is not None and name not in ("chance", "last_frame"):
            save_checkpoint(model, folder / f"{name}.pt", overwrite=True)
    for name in PROBED:
        res["probe"][name] = clicked_probe(models[name], train, val, seed=seed)
    return res


def fit_policies(models: dict[str, Any], train, knob: str, cfg: ReproduceConfig, seed: int,
                 folder: Path | None = None, progress: bool = True) -> dict[str, Any]:
    """Step 3: the blind rows (chance, timer, threshold) and Algorithm 1 for every learned row.

    With a `folder`, each row's Q-network goes to ``q_<row>.pt`` and, last, ``policies.json``
    names every learned row's files with their digests (what `load_policy` reads back).

    Returns:
        Row name -> policy, in `ROWS` order except the oracle.
    """
    hold = plan_hold_steps(train) if cfg.fixed_hold else None
    policies: dict[str, Any] = {
        "chance": ChanceController(knob, episode_seeds(seed, "controller", 0, 1)[0]),
        "threshold": ThresholdPolicy.fit(train),
        "timer": fit_timer(train),
    }
    q_ours = dataclasses.replace(cfg.q, seed=seed)
    learned = {"non_recurrent": ("non_recurrent", q_ours, True, hold), "lstm": ("lstm", q_ours, True, hold),
               "ours_no_explore": ("ours", q_ours, False, hold), "ours": ("ours", q_ours, True, hold),
               "ours_paper": ("ours_paper", dataclasses.replace(cfg.q_paper, seed=seed), True, None)}
    for row, (name, qcfg, explore, row_hold) in learned.items():
        q, _ = train_q(models[name], train, explore=explore, config=qcfg, progress=progress)
        if folder is not None:
            save_q(q, folder / f"q_{row}.pt", overwrite=True)
        policies[row] = LatentQPolicy(models[name], q, name=row, hold_steps=row_hold)
    if folder is not None:
        atomic_write_text(folder / POLICIES, json.dumps(  # written last: it vouches for the files it names
            {row: {"model": f"{name}.pt", "q": f"q_{row}.pt", "hold_steps": h,
                   "sha256": {f: sha256_file(folder / f) for f in (f"{name}.pt", f"q_{row}.pt")}}
             for row, (name, _, _, h) in learned.items()}, indent=1))
    return {row: policies[row] for row in ROWS if row in policies}


def evaluate_rows(policies: dict[str, Any], knob: str, cfg: ReproduceConfig, seed: int) -> dict[str, Any]:
    """Step 4: every row closed loop on the seed's evaluation episodes, and the oracle beside them.

    Returns:
        ``{"success": ..., "timing": ..., "timer_plan": [hold, rotate]}`` as in ``results.json``.
    """
    runs = {row: closed_loop(policies[row], knob, cfg.episodes, seed=seed) for row in ROWS if row != "oracle"}
    runs["oracle"] = best_oracle(knob, cfg.episodes, seed, hold=policies["timer"].hold)
    res: dict[str, Any] = {"success": {}, "timing": {}}
    for row in ROWS:
        r = runs[row]
        res["success"][row] = {"rate": r["rate"], "ci95": r["ci95"], "episodes": r["episodes"],
                               "failures": r["failures"], **({"k": r["k"]} if "k" in r else {})}
        res["timing"][row] = r["timing"]
    res["timer_plan"] = [int(policies["timer"].hold), int(policies["timer"].rotate)]
    return res


def run_knob(knob: str, cfg: ReproduceConfig, out: Path, seed: int = 0, progress: bool = True) -> dict[str, Any]:
    """Every row for one knob and one seed (steps 1-4 above); checkpoints go to `out/<knob>/`."""
    data = dataset_for_seed(knob, seed)
    train, val = data.split(cfg.val_fraction, seed=seed)
    models = build_models(cfg, data.obs_dim, data.n_actions, seed)
    scores = train_models(models, train, val, cfg, seed, out / knob, progress)
    policies = fit_policies(models, train, knob, cfg, seed, out / knob, progress)
    rows = evaluate_rows(policies, knob, cfg, seed)
    return {"prediction": scores["prediction"], "success": rows["success"], "timing": rows["timing"],
            "history": scores["history"], "probe": scores["probe"], "timer_plan": rows["timer_plan"]}


def best_oracle(knob: str, episodes: int, seed: int, hold: int, delays=(0, 1, 2, 3)) -> dict[str, Any]:
    """The click oracle with the best delay k in `delays` on the evaluation episodes (an upper bound)."""
    best = None
    for k in delays:
        r = closed_loop(ClickOracle(k, hold=int(hold)), knob, episodes, seed=seed)
        if best is None or r["rate"] > best["rate"]:
            best = {**r, "k": k}
    return best


def checkpoint_dir(run: str | os.PathLike, knob: str, seed: int | None = None) -> Path:
    """Folder of one knob's checkpoints in a `reproduce` output (`ours.pt`, `q_ours.pt`, ...).

    Args:
        run: the `reproduce` output folder.
        knob: knob name.
        seed: which seed's models; None = the first seed of the run's `results.json`
            (or the only `seed_*` folder).

    Raises:
        FileNotFoundError: the folder is not there.
    """
    run = Path(run)
    if seed is None:
        res = run / "results.json"
        if res.exists():
            seed = int(json.loads(res.read_text())["config"]["seeds"][0])
        else:
            found = sorted(run.glob("seed_*"))
            if len(found) != 1:
                raise FileNotFoundError(f"{run}: no results.json and {len(found)} seed_* folders; give the seed")
            seed = int(found[0].name.split("_", 1)[1])
    folder = run / f"seed_{seed}" / knob
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no checkpoints of {knob} for seed {seed} in this run")
    return folder


def load_policy(run: str | os.PathLike, knob: str, row: str = "ours", seed: int | None = None) -> LatentQPolicy:
    """A learned closed-loop policy of a `reproduce` output, as it was evaluated.

    Args:
        run: the `reproduce` output folder.
        knob: knob name.
        row: a learned row (`ours`, `ours_paper`, `ours_no_explore`, `lstm`, `non_recurrent`).
        seed: which seed's models (None: the run's first seed).
    """
    folder = checkpoint_dir(run, knob, seed)
    path = folder / POLICIES
    try:
        spec = json.loads(path.read_text())
        entry = spec[row] if isinstance(spec, dict) else None
    except FileNotFoundError:
        raise RunError(f"{path} is missing: an incomplete run (interrupted?); run reproduce again") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunError(f"{path}: not valid JSON ({err})") from None
    except KeyError:
        raise RunError(f"{path}: no learned row {row!r}; rows: {sorted(spec)}") from None
    if not isinstance(entry, dict) or not {"model", "q", "hold_steps"} <= set(entry):
        raise RunError(f"{path}: damaged entry for {row!r}")
    for name, digest in entry.get("sha256", {}).items():
        if not (folder / name).is_file() or sha256_file(folder / name) != digest:
            raise RunError(f"{folder / name} is missing or does not match {path} (changed after the run)")
    return LatentQPolicy(load_checkpoint(folder / entry["model"]), load_q(folder / entry["q"]), name=row,
                         hold_steps=entry["hold_steps"])


def _worker_init() -> None:
    """Pool workers: Ctrl-C is the parent's to handle; SIGTERM (from `Pool.terminate`)
    exits through ``finally`` blocks, so a worker never leaves a temp file."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_143)


def _exit_143(signum, frame) -> None:
    raise SystemExit(143)


def _run_parallel(jobs: list, workers: int) -> list:
    """`_run_job` over `jobs` in spawned worker processes; Ctrl-C / SIGTERM stop them all quietly."""
    ctx = multiprocessing.get_context("spawn")
    sigint = signal.signal(signal.SIGINT, signal.SIG_IGN)  # workers are born ignoring Ctrl-C
    try:
        pool = ctx.Pool(processes=workers, initializer=_worker_init)
    finally:
        signal.signal(signal.SIGINT, sigint)
    try:
        done = pool.map(_run_job, jobs, chunksize=1)
        pool.close()
        return done
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


def _run_job(job) -> dict[str, Any]:
    """One (knob, seed) in a worker process: one torch thread (small models; 2 cores)."""
    import torch

    knob, seed, cfg, out, progress = job
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return run_knob(knob, cfg, out, seed=seed, progress=progress)
    finally:
        torch.set_num_threads(threads)


def _pooled_timing(parts: list[dict]) -> dict[str, Any]:
    """Mean and std of the stop delay over the successes of all seeds (exact pooling)."""
    parts = [p for p in parts if p["n"]]
    n = sum(p["n"] for p in parts)
    if not n:
        return {"mean_s": None, "std_s": None, "n": 0}
    mean = sum(p["n"] * p["mean_s"] for p in parts) / n
    var = sum(p["n"] * (p["std_s"] ** 2 + (p["mean_s"] - mean) ** 2) for p in parts) / n
    return {"mean_s": mean, "std_s": float(np.sqrt(var)), "n": n}


def aggregate(per_seed: dict[int, dict[str, dict[str, Any]]]) -> dict[str, Any]:
    """Across seeds: success mean / std / min with a pooled Wilson interval, pooled timing,
    mean prediction errors (and their std across seeds), mean probes.

    Args:
        per_seed: seed -> knob -> the result of `run_knob`.
    """
    seeds = sorted(per_seed)
    knobs = list(per_seed[seeds[0]])
    out: dict[str, Any] = {"prediction": {}, "prediction_seed_std": {}, "success": {}, "timing": {},
                           "timing_by_row": {}, "probe": {}}
    for knob in knobs:
        runs = [per_seed[s][knob] for s in seeds]
        out["prediction"][knob], out["prediction_seed_std"][knob] = {}, {}
        for m in runs[0]["prediction"]:
            hs = runs[0]["prediction"][m]
            out["prediction"][knob][m] = {h: [float(np.mean([r["prediction"][m][h][i] for r in runs])) for i in (0, 1)]
                                          for h in hs}
            out["prediction_seed_std"][knob][m] = {h: float(np.std([r["prediction"][m][h][0] for r in runs]))
                                                   for h in hs}
        out["success"][knob], out["timing_by_row"][knob] = {}, {}
        for row in ROWS:
            cells = [r["success"][row] for r in runs]
            rates = [c["rate"] for c in cells]
            k = sum(round(c["rate"] * c["episodes"]) for c in cells)
            n = sum(c["episodes"] for c in cells)
            fails: dict[str, int] = {}
            for c in cells:
                for reason, v in c["failures"].items():
                    fails[reason] = fails.get(reason, 0) + v
            out["success"][knob][row] = {"rate": float(np.mean(rates)), "rate_std": float(np.std(rates)),
                                         "rate_min": float(np.min(rates)), "rates": rates,
                                         "ci95": list(wilson_interval(k, n)), "episodes": n,
                                         "failures": dict(sorted(fails.items(), key=lambda kv: -kv[1]))}
            if "k" in cells[0]:  # the oracle's delay, per seed
                out["success"][knob][row]["k"] = [c["k"] for c in cells]
            out["timing_by_row"][knob][row] = _pooled_timing([r["timing"][row] for r in runs])
        out["timing"][knob] = out["timing_by_row"][knob]["ours"]
        out["probe"][knob] = {m: float(np.mean([r["probe"][m] for r in runs])) for m in runs[0]["probe"]}
    return out


def reproduce(cfg: ReproduceConfig, out: str | os.PathLike, force: bool = False,
              progress: bool = True) -> dict[str, Any]:
    """Run everything and write `results.json` and `tables.md` into `out`.

    Seed `s` writes its checkpoints under `out/seed_<s>/<knob>/`.

    Raises:
        FileExistsError: `out/results.json` exists and `force` is False.
    """
    out = Path(out)
    if (out / "results.json").exists() and not force:
        raise FileExistsError(f"{out / 'results.json'} exists; pass --force to overwrite")
    if not cfg.seeds:
        raise ValueError("ReproduceConfig.seeds is empty")
    with output_folder(out):
        return _reproduce(cfg, out, progress)


def _reproduce(cfg: ReproduceConfig, out: Path, progress: bool) -> dict[str, Any]:
    for name in ("results.json", "tables.md"):  # the old results go first: never beside new checkpoints
        (out / name).unlink(missing_ok=True)
    for s in cfg.seeds:
        for k in cfg.knobs:
            (out / f"seed_{s}" / k / POLICIES).unlink(missing_ok=True)
    t0 = time.time()
    jobs = [(k, s, cfg, out / f"seed_{s}", False) for s in cfg.seeds for k in cfg.knobs]
    if cfg.workers > 1 and len(jobs) > 1:
        done = _run_parallel(jobs, min(cfg.workers, len(jobs)))
    else:
        done = [_run_job(j[:4] + (progress,)) for j in jobs]
    per_seed: dict[int, dict[str, Any]] = {}
    for (knob, seed, *_), r in zip(jobs, done):
        per_seed.setdefault(seed, {})[knob] = r
    results: dict[str, Any] = aggregate(per_seed)
    results["seeds"] = {str(s): {knob: {k: v for k, v in r.items() if k != "history"} for knob, r in runs.items()}
                        for s, runs in per_seed.items()}
    results["histories"] = {str(s): {knob: r["history"] for knob, r in runs.items()} for s, runs in per_seed.items()}
    results["config"] = dataclasses.asdict(cfg)
    results["versions"] = versions()
    results["wall_time_s"] = time.time() - t0
    atomic_write_text(out / "results.json", json.dumps(results, indent=1, default=float))
    atomic_write_text(out / "tables.md", tables_markdown(results))
    return results


def _fmt(x, pct=False):
    if x is None:
        return "–"
    return f"{100 * x:.1f}" if pct else (f"{x:.3g}" if abs(x) < 1e4 else f"{x:.1e}")


def tables_markdown(results: dict[str, Any]) -> str:
    """Tables I and II (mean across seeds, with the spread) beside the paper's numbers, the probe,
    failure reasons, the configuration and versions."""
    knobs = list(results["prediction"])
    seeds = list(results["config"]["seeds"])
    multi = len(seeds) > 1
    lines = ["# Reproduction of Tables I and II", "",
             f"Wall time: {results['wall_time_s']:.0f} s. Seeds {', '.join(map(str, seeds))} (each: new data, "
             f"models and evaluation episodes), quick={results['config']['quick']}.", "",
             "## Table I (left): multi-step haptic prediction error (L2 over 44 values, held-out sequences)", "",
             "Mean ± std over held-out steps" + (" (averaged over seeds; ± across seeds in brackets)" if multi else "")
             + ". `last_frame` repeats o_t (persistence); `chance` draws a random training frame.", "",
             "| knob | model | 1 step | 5 steps | 10 steps | paper 1 / 5 / 10 |", "|---|---|---|---|---|---|"]
    for knob in knobs:
        for m, v in results["prediction"][knob].items():
            p = PAPER["prediction"].get(m, (None,) * 3)
            spread = results.get("prediction_seed_std", {}).get(knob, {}).get(m, {})
            cells = [f"{_fmt(v[h][0])} ± {_fmt(v[h][1])}" + (f" [{_fmt(spread[h])}]" if multi and h in spread else "")
                     for h in ("1", "5", "10")]
            lines.append(f"| {knob} | {m} | " + " | ".join(cells) + " | " + " / ".join(_fmt(x) for x in p) + " |")
    lines += ["", "The paper's units differ (its own normalisation); compare the shapes across horizons.", "",
              "## Table I (right): closed-loop success rate, %", "",
              ("Mean ± std across seeds, (minimum seed), [95 % Wilson interval of all episodes pooled]. "
               if multi else "[95 % Wilson interval]. ")
              + "Blind rows first (`chance`, `timer`: the best fixed plan tuned on the training split); "
              "`oracle` stops k steps after the simulator's click: an upper bound, not a policy.", "",
              "| row | " + " | ".join(knobs) + " | paper (" + " / ".join(KNOBS) + ") |",
              "|---|" + "---|" * len(knobs) + "---|"]
    for row in ROWS:
        cells = []
        for knob in knobs:
            s = results["success"][knob][row]
            lo, hi = s["ci95"]
            if multi:
                cells.append(f"{_fmt(s['rate'], True)} ± {_fmt(s['rate_std'], True)} ({_fmt(s['rate_min'], True)}) "
                             f"[{_fmt(lo, True)}, {_fmt(hi, True)}]")
            else:
                cells.append(f"{_fmt(s['rate'], True)} [{_fmt(lo, True)}, {_fmt(hi, True)}] (n={s['episodes']})")
        paper = " / ".join(_fmt(x) for x in PAPER["success"].get(row, (None,) * 3))
        lines.append(f"| {row} | " + " | ".join(cells) + f" | {paper} |")
    if multi:
        lines += ["", "Per seed (%):", "", "| row | " + " | ".join(knobs) + " |", "|---|" + "---|" * len(knobs)]
        for row in ROWS:
            per_seed = (" / ".join(_fmt(r, True) for r in results["success"][k][row]["rates"]) for k in knobs)
            lines.append(f"| {row} | " + " | ".join(per_seed) + " |")
    lines += ["", "## Table II: stop time minus click time on successes, s (mean ± std, all seeds pooled)", "",
              "| row | " + " | ".join(knobs) + " |", "|---|" + "---|" * len(knobs)]
    for row in ROWS:
        cells = []
        for knob in knobs:
            t = results["timing_by_row"][knob][row]
            cells.append("–" if t["mean_s"] is None else f"{t['mean_s']:.2f} ± {t['std_s']:.2f} (n={t['n']})")
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    lines.append("| paper (ours) | " + " | ".join(f"{m:.2f} ± {s:.2f}" for m, s in
                                                (PAPER["timing"][k] for k in knobs)) + " |")
    lines += ["", "## Does the state keep the click? (linear probe, held-out rotating frames)", "",
              "Accuracy of a logistic-regression probe of \"clicked yet\" (labels from the simulator, for "
              "evaluation only) from each representation's state; `last_frame` probes the raw frame.", "",
              "| knob | " + " | ".join(PROBED) + " |", "|---|" + "---|" * len(PROBED)]
    for knob in knobs:
        lines.append(f"| {knob} | " + " | ".join(f"{results['probe'][knob][m]:.3f}" for m in PROBED) + " |")
    lines += ["", "## Failure reasons (closed loop, all seeds)", "", "| knob | row | failures |", "|---|---|---|"]
    for knob in knobs:
        for row in ROWS:
            f = results["success"][knob][row]["failures"]
            lines.append(f"| {knob} | {row} | " + (", ".join(f"{k} {v}" for k, v in f.items()) or "none") + " |")
    lines += ["", "## Configuration", "", "```json", json.dumps(results["config"], indent=1, default=str), "```",
              "", "## Versions", "", "```json", json.dumps(results["versions"], indent=1), "```", ""]
    return "\n".join(lines)
