"""Closed-loop success of the learned rows of two `reproduce` run folders, on the "tune" stream.

For each knob and seed present in both folders, loads a learned row's policy from each
(`haptic_click.reproduce.load_policy`: the models and Q-networks as the run evaluated them) and
runs it on the same fresh episodes of the "tune" seed stream, never the "evaluate" episodes that
`reproduce` reports. Use it to judge a change of the representation (a run with a changed
`ReproduceConfig` against the default) before paying for the full run. Prints the success
rate, the failure reasons and the stop delay; with ``--prediction`` also each run's held-out
prediction error at 1 / 5 / 10 steps of `ours` and `lstm` beside `last_frame`, and ours' "clicked
yet" probe (the runs' models on the held-out split of the standard data for that seed). Writes
every cell to `bench/results/compare_runs.json` (``--out``). Not a test: it asserts nothing.

    python bench/compare_runs.py RUN_A RUN_B [--knobs speaker] [--seeds 0] [--rows ours] [--episodes 300]
        [--prediction]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs=2, help="two reproduce output folders")
    ap.add_argument("--knobs", nargs="+", default=["stirrer", "speaker", "fan"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--rows", nargs="+", default=["ours"], help="learned rows (ours, ours_no_explore, lstm, ...)")
    ap.add_argument("--episodes", type=int, default=300, help="tune-stream episodes per cell")
    ap.add_argument("--prediction", action="store_true", help="also the held-out prediction errors and the probe")
    ap.add_argument("--out", default="compare_runs.json", help="results file name in bench/results")
    args = ap.parse_args()

    import torch

    torch.set_num_threads(1)
    from haptic_click.control.closed_loop import closed_loop
    from haptic_click.reproduce import load_policy
    from haptic_click.store.fileio import atomic_write_text
    from haptic_click.store.runs import RunError

    t0 = time.time()
    cells, predictions = [], []
    for seed in args.seeds:
        for knob in args.knobs:
            if args.prediction:
                predictions += prediction_cells(args.runs, knob, seed)
            for row in args.rows:
                for run in args.runs:
                    try:
                        policy = load_policy(run, knob, row, seed=seed)
                    except RunError as err:  # an incomplete run: say so, keep the other cells
                        cells.append({"run": run, "knob": knob, "seed": seed, "row": row, "missing": str(err)})
                        print(f"{knob:8s} seed {seed} {row:16s} {run:28s} missing: {err}")
                        continue
                    res = closed_loop(policy, knob, args.episodes, seed=seed, stream="tune")
                    cell = {
                        "run": run,
                        "knob": knob,
                        "seed": seed,
                        "row": row,
                        "rate": res["rate"],
                        "ci95": res["ci95"],
                        "failures": res["failures"],
                        "stop_delay_s": res["timing"],
                    }
                    cells.append(cell)
                    t = res["timing"]
                    print(
                        f"{knob:8s} seed {seed} {row:16s} {run:28s} {100 * res['rate']:5.1f} %  "
                        f"delay {t['mean_s']:.2f} ± {t['std_s']:.2f} s  {res['failures']}",
                        flush=True,
                    )
    atomic_write_text(
        Path(__file__).parent / "results" / args.out,
        json.dumps(
            {
                "benchmark": "compare_runs",
                "script": "bench/compare_runs.py",
                "args": vars(args),
                "cells": cells,
                "prediction": predictions,
                "wall_time_s": time.time() - t0,
            },
            indent=1,
            default=float,
        ),
    )


def prediction_cells(runs: list[str], knob: str, seed: int) -> list[dict]:
    """Held-out L2 error at 1 / 5 / 10 steps of each run's `ours` and `lstm` and of `last_frame`,
    with ours' "clicked yet" probe, on the split the first run's `seed` trained on (`run_split`)."""
    from haptic_click.evaluate.latent import clicked_probe
    from haptic_click.evaluate.prediction import prediction_error
    from haptic_click.models import LastFramePredictor
    from haptic_click.reproduce import checkpoint_dir
    from haptic_click.reproduce.pipeline import run_split
    from haptic_click.store.checkpoint import load_checkpoint

    train, val = run_split(runs[0], knob, seed)
    models = {("-", "last_frame"): LastFramePredictor(val.obs_dim, val.n_actions)}
    for run in runs:
        for name in ("ours", "lstm"):
            models[(run, name)] = load_checkpoint(checkpoint_dir(run, knob, seed) / f"{name}.pt")
    out = []
    for (run, name), model in models.items():
        err = prediction_error(model, val)
        cell = {"run": run, "knob": knob, "seed": seed, "model": name, "prediction": [err[h][0] for h in (1, 5, 10)]}
        if name == "ours":
            cell["probe"] = clicked_probe(model, train, val, seed=seed)
        out.append(cell)
        probe = f"  probe {cell['probe']:.3f}" if "probe" in cell else ""
        print(
            f"{knob:8s} seed {seed} {name:10s} {run:28s} " + " / ".join(f"{e:.3f}" for e in cell["prediction"]) + probe
        )
    return out


if __name__ == "__main__":
    main()
