"""How well can anything predict the frames? A forecaster that knows the simulator's whole state.

The knob's physics is deterministic given an episode's parameters; the only randomness after
the grasp is the sensor's (white noise and the baseline's random walk, `sim.sensor`). So the
best h-step forecast of ``o_{t+h}`` given everything the simulator knows at ``t`` and the recorded
actions ``a_{t+1..t+h}`` is the mean over the sensor's future noise, estimated here by running
copies of the simulator from its exact state at ``t`` with fresh noise (``--draws`` copies; and
once with the noise set to zero). It reads the ground truth: a floor for every forecaster, not
a forecaster. Its error is the part of Table I no model can remove; what a learned model adds
above it is what it does not know of the state.

On the same fresh episodes (chance controller, the "tune" stream, never one `reproduce` trains
or reports on) it scores persistence (``o_t``) and, given a `reproduce` folder, its ours and
LSTM models of every knob and seed (``--run``), with the L2 error over the 44 values of
`evaluate.prediction`. Prints one line per knob and predictor and writes JSON (``--out``); it
asserts nothing.

Where does a forecaster's error grow with the horizon? ``by_click`` splits the starts ``t`` that
have 10 steps ahead inside the episode (the same starts at every horizon): holding, turning with
no click in the next 10 steps, the click within them (``t < click <= t + 10``, the click's frame
from the ground truth), after the click. The click's time is what the task hides, and the full
state knows it.

    python bench/forecast_ceiling.py [--knobs fan] [--episodes 64] [--draws 8] [--run runs/full]
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np
import torch
from report import machine, run_timed, write_report

from haptic_click.sim.batch import NOISE_AHEAD, BatchSim
from haptic_click.sim.controller import ChanceController
from haptic_click.sim.knobs import KNOB_NAMES
from haptic_click.sim.seeding import episode_seeds
from haptic_click.store.checkpoint import load_checkpoint

HORIZONS = (1, 5, 10)


def record(knob: str, n: int, seed: int) -> tuple[dict, list[BatchSim]]:
    """Run `n` chance-controller episodes; return their arrays and a copy of the simulator after every step."""
    sim = BatchSim(knob, episode_seeds(seed, "tune", 0, n), kernel="numpy")
    ctrl = ChanceController(knob, episode_seeds(seed, "tune", n, 2 * n))
    obs = sim.reset()
    ctrl.reset(n)
    assert not sim._shared_rows, "every episode must have its own generator"
    frames, acts, states = [obs], [np.zeros(n, np.int64)], [copy.deepcopy(sim)]
    lengths = np.ones(n, np.int64)
    while not sim.done.all():
        live = ~sim.done
        obs, *_ = sim.step(np.where(live, ctrl.act(obs), 0))
        lengths += live
        frames.append(obs), acts.append(np.where(live, sim.phase, 0)), states.append(copy.deepcopy(sim))
    pad = np.arange(len(frames))[None, :] < lengths[:, None]
    arrays = {
        "obs": (np.stack(frames, 1) * pad[..., None]).astype(np.float32),
        "actions": np.stack(acts, 1) * pad,
        "lengths": lengths,
        "click_step": np.asarray(sim.click_step).copy(),  # the frame index of the click, -1: none
    }
    return arrays, states


def continue_from(state: BatchSim, actions: np.ndarray, noise_seed: int | None | str) -> list[np.ndarray]:
    """Frames of the next ``len(actions)`` steps from a copy of `state`: fresh sensor noise
    (`noise_seed`), none at all (``None``), or the recorded episode's own (``"same"``)."""
    sim = copy.deepcopy(state)
    if noise_seed == "same":
        pass
    elif noise_seed is None:
        sim._noise[:] = 0.0
        sim._noise_at[:] = 0  # the zeroed buffer lasts NOISE_AHEAD reads, more than the horizon
        assert actions.shape[0] < NOISE_AHEAD
    else:
        seqs = np.random.SeedSequence(noise_seed).spawn(sim.n)
        sim.rngs = [np.random.default_rng(s) for s in seqs]
        sim._noise_at[:] = NOISE_AHEAD  # the next read draws a new block from the new generator
        sim._index_generators()
    return [sim.step(a)[0] for a in actions]


def ceiling_predictions(
    arrays: dict, states: list[BatchSim], draws: int, seed: int
) -> dict[str, dict[int, np.ndarray]]:
    """``{"mean of draws" | "no noise": {h: [B, T, 44]}}``: the full-state forecasts of every step."""
    obs, acts = arrays["obs"], arrays["actions"]
    b, t, d = obs.shape
    hmax = max(HORIZONS)
    padded = np.concatenate([acts, np.zeros((b, hmax), acts.dtype)], 1)
    out = {name: {h: np.zeros((b, t, d), np.float32) for h in HORIZONS} for name in ("mean of draws", "no noise")}
    for i in range(t - 1):
        ahead = padded[:, i + 1 : i + 1 + hmax].T  # [H, B]
        if i % 10 == 0:  # the copy is the episode: with its own noise it repeats the recorded frames
            same = np.stack(continue_from(states[i], ahead, "same"), 1)[:, : t - 1 - i]
            inside = np.arange(i + 1, i + 1 + same.shape[1])[None, :] < arrays["lengths"][:, None]
            assert np.array_equal(same[inside], obs[:, i + 1 : i + 1 + same.shape[1]][inside]), i
        runs = {"no noise": [continue_from(states[i], ahead, None)]}
        runs["mean of draws"] = [continue_from(states[i], ahead, seed * 100_003 + i * 1_009 + k) for k in range(draws)]
        for name, copies in runs.items():
            for h in HORIZONS:
                out[name][h][:, i] = np.mean([c[h - 1] for c in copies], axis=0)
    return out


def errors_of(pred: dict[int, np.ndarray], arrays: dict, starts: np.ndarray | None = None) -> dict[int, float]:
    """Mean L2 error at every horizon over the steps with ``t + h`` inside the episode (as
    `prediction_errors`), or over the starts ``t`` where `starts` [B, T] is True."""
    obs, lengths = arrays["obs"], arrays["lengths"]
    t = obs.shape[1]
    out = {}
    for h in HORIZONS:
        valid = np.arange(t - h)[None, :] + h < lengths[:, None]
        if starts is not None:
            valid &= starts[:, : t - h]
        err = np.linalg.norm(pred[h][:, : t - h] - obs[:, h:], axis=-1)
        out[h] = float(err[valid].mean())
    return out


def click_groups(arrays: dict) -> dict[str, np.ndarray]:
    """[B, T] start masks of `by_click`: the starts ``t`` with all of ``HORIZONS`` inside the
    episode, split into holding (``a_{t+1}`` is hold), turning with the click more than
    ``max(HORIZONS)`` steps ahead (or never), the click within them, and after the click."""
    acts = arrays["actions"]
    b, t = acts.shape
    hmax = max(HORIZONS)
    start = np.arange(t)[None, :]
    full = start + hmax < arrays["lengths"][:, None]
    click = np.where(arrays["click_step"] >= 0, arrays["click_step"], t + hmax)[:, None]
    holding = np.concatenate([acts[:, 1:] == 0, np.zeros((b, 1), bool)], 1)
    ahead = (start < click) & (click <= start + hmax)
    after = start >= click
    return {
        "holding": full & holding & ~ahead & ~after,
        f"turning, no click within {hmax} steps": full & ~holding & ~ahead & ~after,
        f"click within {hmax} steps": full & ahead,
        "after the click": full & after,
    }


def model_predictions(path: Path, arrays: dict) -> dict[int, np.ndarray]:
    """``{h: [B, T, D]}``: a checkpoint's h-step forecasts from every step (`errors_of` scores them
    as `evaluate.prediction.prediction_errors` does: the same figures to float32 rounding)."""
    model = load_checkpoint(path).eval()
    with torch.no_grad():
        pred = model.predict(torch.as_tensor(arrays["obs"]), torch.as_tensor(arrays["actions"]), HORIZONS)
    return {h: p.numpy() for h, p in pred.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knobs", nargs="+", default=list(KNOB_NAMES))
    ap.add_argument("--episodes", type=int, default=64)
    ap.add_argument("--draws", type=int, default=8, help="noisy continuations averaged per step")
    ap.add_argument("--seed", type=int, default=0, help="seed of the tune stream")
    ap.add_argument("--run", default=None, help="a reproduce folder: score its ours and lstm models too")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "forecast_ceiling.json"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    results: dict[str, dict] = {}
    by_click: dict[str, dict] = {}
    for knob in args.knobs:
        arrays, states = record(knob, args.episodes, args.seed)
        preds = {"last_frame": {h: arrays["obs"] for h in HORIZONS}}
        for name, pred in ceiling_predictions(arrays, states, args.draws, args.seed).items():
            preds[f"full state ({name})"] = pred
        rows = {name: errors_of(pred, arrays) for name, pred in preds.items()}
        if args.run:
            for folder in sorted(Path(args.run).glob("seed_*")):
                for rep in ("ours", "lstm"):
                    name = f"{rep} ({folder.name})"
                    preds[name] = model_predictions(folder / knob / f"{rep}.pt", arrays)
                    rows[name] = errors_of(preds[name], arrays)
        results[knob] = rows
        groups = click_groups(arrays)
        by_click[knob] = {
            group: {"starts": int(mask.sum()), **{name: errors_of(p, arrays, mask) for name, p in preds.items()}}
            for group, mask in groups.items()
        }
        for name, errs in rows.items():
            figures = " / ".join(f"{errs[h]:.3f}" for h in HORIZONS)
            print(f"{knob:8s} {name:28s} {figures}   10-step / 1-step {errs[10] / errs[1]:.2f}", flush=True)
        for group, table in by_click[knob].items():
            print(f"{knob:8s} {group} ({table['starts']} starts):")
            for name in preds:
                errs = table[name]
                figures = " / ".join(f"{errs[h]:.3f}" for h in HORIZONS)
                print(f"{knob:8s}   {name:26s} {figures}   10-step / 1-step {errs[10] / errs[1]:.2f}", flush=True)
    write_report(
        args.out,
        {
            "script": "bench/forecast_ceiling.py",
            "benchmark": "forecast_ceiling",
            "args": vars(args),
            "horizons": list(HORIZONS),
            "results": results,
            "by_click": by_click,
            "machine": machine(),
        },
    )


if __name__ == "__main__":
    run_timed(main)
