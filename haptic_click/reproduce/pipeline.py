"""`haptic-click reproduce`: every row of the paper's Tables I and II on all three knobs.

For each knob: train the representations (ours, LSTM, non-recurrent, and the
chance predictor) on the training split of the data, measure multi-step
prediction on the held-out split, learn Q-functions offline (Algorithm 1;
ours also without exploration), tune the threshold detector on the training
split, fit the blind timer (the best fixed plan) on the training split, then
run every policy closed loop on fresh evaluation episodes, beside the click
oracle (reads the simulator's click: an upper bound, not a policy).
Writes `results.json`, `tables.md` and the checkpoints. The settings are `config.ReproduceConfig`.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from ..control.closed_loop import closed_loop
from ..control.policy import LatentQPolicy, ThresholdPolicy, fit_timer, plan_hold_steps
from ..data.collection import collect
from ..data.standard import dataset_for_seed
from ..evaluate.latent import clicked_probe
from ..evaluate.prediction import prediction_error
from ..learn.qlearn import train_q
from ..learn.train import train_elbo
from ..models import ChancePredictor, HapticPOMDP, LastFramePredictor, LSTMPredictor, NonRecurrent
from ..sim import ChanceController, ClickOracle
from ..sim.seeding import episode_seeds
from ..store.checkpoint import save_checkpoint, save_q
from ..store.fileio import atomic_write_text, sha256_file
from .config import ReproduceConfig
from .folders import POLICIES
from .tables import PROBED, ROWS


def knob_data(knob: str, cfg: ReproduceConfig, seed: int):
    """Step 0: one seed's data of a knob (`dataset_for_seed`: the standard set for seed 0, else a fresh
    collection of its size), split into ``(train, val)`` as every row sees it."""
    if cfg.data_episodes is None:
        data = dataset_for_seed(knob, seed)
    else:
        data = collect(knob, cfg.data_episodes, cfg.data_episodes, seed=seed, progress=False)
    return data.split(cfg.val_fraction, seed=seed)


def run_split(run: str | Path, knob: str, seed: int):
    """The ``(train, val)`` split a `reproduce` folder's `seed` trained on: `knob_data` at the data size
    and the held-out share its ``results.json`` records."""
    conf = json.loads((Path(run) / "results.json").read_text())["config"]
    cfg = dataclasses.replace(ReproduceConfig(), data_episodes=conf["data_episodes"], val_fraction=conf["val_fraction"])
    return knob_data(knob, cfg, seed)


REPRESENTATIONS = ("ours", "ours_paper", "lstm", "non_recurrent", "chance", "last_frame")
"""The models `build_models` returns, in its order (the order of the prediction table)."""


def build_models(
    cfg: ReproduceConfig, obs_dim: int, n_actions: int, seed: int, continuous_actions: bool = False
) -> dict[str, Any]:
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


def train_models(
    models: dict[str, Any],
    train,
    val,
    cfg: ReproduceConfig,
    seed: int,
    folder: Path | None = None,
    progress: bool = True,
    knob: str | None = None,
) -> dict[str, Any]:
    """Step 2: train every model (in place), score its prediction error and its "clicked yet" probe.

    Args:
        models: from `build_models` (or some of them).
        train, val: the knob's training and held-out sequences.
        folder: where the learned models' checkpoints go (``<row>.pt``); None = nowhere.
        knob: the knob the data are of (`ReproduceConfig.ours_elbo`); None = your own recordings.

    Returns:
        ``{"prediction": ..., "history": ..., "probe": ...}`` as in ``results.json``.
    """
    res: dict[str, Any] = {"prediction": {}, "history": {}, "probe": {}}
    base = dataclasses.replace(cfg.elbo, seed=seed)
    for name, model in models.items():
        hist = train_elbo(model, train, val, cfg.ours_elbo(seed, knob) if name == "ours" else base, progress=progress)
        res["history"][name] = {"train_loss": hist["train"].get("loss", []), "val_loss": hist["val"].get("loss", [])}
        err = prediction_error(model, val)
        res["prediction"][name] = {str(h): [float(m), float(s)] for h, (m, s) in err.items()}
        if folder is not None and name not in ("chance", "last_frame"):
            save_checkpoint(model, folder / f"{name}.pt", overwrite=True)
    for name in PROBED:
        if name in models:
            res["probe"][name] = clicked_probe(models[name], train, val, seed=seed)
    return res


def blind_policies(train, knob: str, seed: int) -> dict[str, Any]:
    """The rows that learn no representation: chance (its plans from the seed's controller stream), the
    threshold detector and the blind timer (both fitted on the training split)."""
    return {
        "chance": ChanceController(knob, episode_seeds(seed, "controller", 0, 1)[0]),
        "threshold": ThresholdPolicy.fit(train),
        "timer": fit_timer(train),
    }


LEARNED_ROWS = {
    "non_recurrent": ("non_recurrent", True),
    "lstm": ("lstm", True),
    "ours_no_explore": ("ours", False),
    "ours": ("ours", True),
    "ours_paper": ("ours_paper", True),
}
"""The rows learned by Algorithm 1: row -> (the representation it reads, exploration on)."""


def fit_row(
    row: str, model, train, cfg: ReproduceConfig, seed: int, folder: Path | None = None, progress: bool = True
) -> LatentQPolicy:
    """Algorithm 1 for one learned row (`LEARNED_ROWS`) on its trained representation.

    `ours_paper` learns with `cfg.q_paper` and picks every phase itself; the other rows use
    `cfg.q` and, with `cfg.fixed_hold`, hold for the recorded plans' median hold. With a
    `folder`, the Q-network goes to ``q_<row>.pt``.
    """
    _, explore = LEARNED_ROWS[row]
    if row == "ours_paper":
        qcfg, hold = dataclasses.replace(cfg.q_paper, seed=seed), None
    else:
        qcfg, hold = dataclasses.replace(cfg.q, seed=seed), plan_hold_steps(train) if cfg.fixed_hold else None
    q, _ = train_q(model, train, explore=explore, config=qcfg, progress=progress)
    if folder is not None:
        save_q(q, folder / f"q_{row}.pt", overwrite=True)
    return LatentQPolicy(model, q, name=row, hold_steps=hold)


def write_policies(folder: Path, holds: dict[str, int | None]) -> None:
    """``policies.json`` in `folder`: every learned row's model and Q files with their digests and
    hold (row -> hold steps or None); written after them, as it vouches for the files it names."""
    entries = {}
    for row, hold in holds.items():
        name = LEARNED_ROWS[row][0]
        files = (f"{name}.pt", f"q_{row}.pt")
        entries[row] = {
            "model": files[0],
            "q": files[1],
            "hold_steps": hold,
            "sha256": {f: sha256_file(folder / f) for f in files},
        }
    atomic_write_text(folder / POLICIES, json.dumps(entries, indent=1))


def fit_policies(
    models: dict[str, Any],
    train,
    knob: str,
    cfg: ReproduceConfig,
    seed: int,
    folder: Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Step 3: the blind rows (chance, timer, threshold) and Algorithm 1 for every learned row (`fit_row`).

    With a `folder`, each row's Q-network goes to ``q_<row>.pt`` and, last, ``policies.json``
    names every learned row's files with their digests (what `load_policy` reads back).

    Returns:
        Row name -> policy, in `ROWS` order except the oracle.
    """
    policies: dict[str, Any] = blind_policies(train, knob, seed)
    for row, (name, _) in LEARNED_ROWS.items():
        policies[row] = fit_row(row, models[name], train, cfg, seed, folder, progress)
    if folder is not None:
        write_policies(folder, {row: policies[row].hold_steps for row in LEARNED_ROWS})
    return {row: policies[row] for row in ROWS if row in policies}


def evaluate_rows(
    policies: dict[str, Any], knob: str, cfg: ReproduceConfig, seed: int, oracle: bool = True
) -> dict[str, Any]:
    """Step 4: the rows of `policies` closed loop on the seed's evaluation episodes, and the oracle beside them.

    Args:
        policies: row name -> policy (any rows of `ROWS` but the oracle).
        oracle: run the click oracle too (its hold is the timer's: `policies` must hold "timer").

    Returns:
        ``{"success": ..., "timing": ...}`` in `ROWS` order, with ``"timer_plan": [hold, rotate]`` when
        `policies` holds the timer, as in ``results.json``.
    """
    runs = {row: closed_loop(policies[row], knob, cfg.episodes, seed=seed) for row in ROWS if row in policies}
    if oracle:
        runs["oracle"] = best_oracle(knob, cfg.episodes, seed, hold=policies["timer"].hold)
    res: dict[str, Any] = {"success": {}, "timing": {}}
    for row in ROWS:
        if row not in runs:
            continue
        r = runs[row]
        res["success"][row] = {
            "rate": r["rate"],
            "ci95": r["ci95"],
            "episodes": r["episodes"],
            "failures": r["failures"],
            **({"k": r["k"]} if "k" in r else {}),
        }
        res["timing"][row] = r["timing"]
    if "timer" in policies:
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


def run_knob(knob: str, cfg: ReproduceConfig, out: Path, seed: int = 0, progress: bool = True) -> dict[str, Any]:
    """Every row for one knob and one seed (steps 1-4 above); checkpoints go to `out/<knob>/`."""
    train, val = knob_data(knob, cfg, seed)
    models = build_models(cfg, train.obs_dim, train.n_actions, seed)
    scores = train_models(models, train, val, cfg, seed, out / knob, progress, knob)
    policies = fit_policies(models, train, knob, cfg, seed, out / knob, progress)
    rows = evaluate_rows(policies, knob, cfg, seed)
    return {
        "prediction": scores["prediction"],
        "success": rows["success"],
        "timing": rows["timing"],
        "history": scores["history"],
        "probe": scores["probe"],
        "timer_plan": rows["timer_plan"],
    }
