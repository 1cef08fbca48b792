"""How soon after the click can a stop succeed? The click oracle at every delay, per knob.

`ClickOracle(k)` holds for the recorded plans' median hold, rotates, and stops k control steps
after the simulator's click (it reads the ground truth: an upper bound, not a policy). Its
success at each k says how early a stop may come: a stop-delay aim below the earliest k that
succeeds cannot be met by any policy. Per episode, the smallest delay that succeeds bounds every
policy's stop on it from below, so ``earliest`` reports the mean stop delay of a clairvoyant
oracle that stops each episode at its own earliest successful delay, and ``bound`` the least mean
delay on successes any policy can have at a success rate of 90, 95 and 99 % (the mean of that share
of the episodes' earliest delays, smallest first; the delays tried must start at 0). Episodes of the
"tune" stream (never the ones `reproduce` reports). Prints one line per knob and delay and writes
JSON (`--out`); asserts nothing.

    python bench/oracle_delays.py [--knobs fan] [--delays 0 1 2 3 4 5 6] [--episodes 300] [--seed 0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from report import machine, run_timed, write_report

import numpy as np

from haptic_click.control.closed_loop import closed_loop
from haptic_click.control.policy import plan_hold_steps
from haptic_click.data.standard import dataset_for_seed
from haptic_click.sim import ClickOracle
from haptic_click.sim.knobs import KNOB_NAMES


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knobs", nargs="+", default=list(KNOB_NAMES))
    ap.add_argument("--delays", nargs="+", type=int, default=list(range(7)), help="steps after the click")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument(
        "--seed", type=int, default=0, help="seed of the tune stream and of the dataset the hold comes from"
    )
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "oracle_delays.json"))
    args = ap.parse_args()
    results: dict[str, dict[str, dict]] = {}
    for knob in args.knobs:
        hold = plan_hold_steps(dataset_for_seed(knob, args.seed))
        results[knob] = {}
        first = np.full(args.episodes, np.inf)  # each episode's earliest successful delay, in seconds
        for k in args.delays:
            r = closed_loop(ClickOracle(k, hold=int(hold)), knob, args.episodes, seed=args.seed, stream="tune")
            ok = np.asarray(r["success"], bool)
            first[ok & np.isinf(first)] = r["timing"]["mean_s"]  # every success of one k stops alike
            results[knob][str(k)] = {
                "rate": r["rate"],
                "ci95": r["ci95"],
                "failures": r["failures"],
                "timing": r["timing"],
            }
            print(
                f"{knob:8s} k={k}  {100 * r['rate']:5.1f} %  stop {r['timing']['mean_s']:.2f} s after the click  "
                f"{r['failures']}",
                flush=True,
            )
        if min(args.delays) == 0:
            results[knob]["earliest"] = _earliest(first)
            print(f"{knob:8s} earliest successful stop per episode: {results[knob]['earliest']}", flush=True)
    write_report(
        args.out,
        {
            "script": "bench/oracle_delays.py",
            "benchmark": "oracle_delays",
            "args": vars(args),
            "results": results,
            "machine": machine(),
        },
    )


def _earliest(first: np.ndarray) -> dict:
    """The clairvoyant oracle's mean delay and the least mean delay on successes at each success rate."""
    done = np.sort(first[np.isfinite(first)])
    bound = {}
    for rate in (0.9, 0.95, 0.99):
        n = int(np.ceil(rate * len(first)))
        bound[str(rate)] = float(done[:n].mean()) if n <= len(done) else None  # None: no policy reaches it
    return {"rate": len(done) / len(first), "mean_s": float(done.mean()), "bound_mean_s": bound}


if __name__ == "__main__":
    run_timed(main)
