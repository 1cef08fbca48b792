"""Closed-loop success of the learned rows of two `reproduce` run folders, on the "tune" stream.

For each knob and seed present in both folders, loads a learned row's policy from each
(`haptic_click.reproduce.load_policy`: the models and Q-networks as the run evaluated them) and
runs it on the same fresh episodes of the "tune" seed stream, never the "evaluate" episodes that
`reproduce` reports. Use it to judge a change of the representation (e.g. a run with
``--prediction-ours`` against the default) before paying for the full run. Prints the success
rate, the failure reasons and the stop delay, and writes every cell to
`bench/results/compare_runs.json` (``--out``). Not a test: it asserts nothing.

    python bench/compare_runs.py RUN_A RUN_B [--knobs speaker] [--seeds 0] [--rows ours] [--episodes 300]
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
    ap.add_argument("--out", default="compare_runs.json", help="results file name in bench/results")
    args = ap.parse_args()

    import torch

    torch.set_num_threads(1)
    from haptic_click.control.closed_loop import closed_loop
    from haptic_click.reproduce import load_policy
    from haptic_click.store.fileio import atomic_write_text

    t0 = time.time()
    cells = []
    for seed in args.seeds:
        for knob in args.knobs:
            for row in args.rows:
                for run in args.runs:
                    res = closed_loop(
                        load_policy(run, knob, row, seed=seed), knob, args.episodes, seed=seed, stream="tune"
                    )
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
                "wall_time_s": time.time() - t0,
            },
            indent=1,
            default=float,
        ),
    )


if __name__ == "__main__":
    main()
