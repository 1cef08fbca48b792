"""Benchmark of the task, not of speed: does the simulator need touch?

For every knob of the standard dataset, on 400 fresh evaluation episodes: the best
blind timer (hold 5/9/13, rotate 2..80 steps), the click oracle (stop k = 0..3 steps
after the simulator's click), the chance controller and the threshold detector tuned on
the standard data. Targets: timer <= 50 %, oracle >= 98 %, chance 25-40 %.

Prints the datasheet's calibration table and writes `bench/results/calibration.json`.
The same numbers go into `datasets/knobs-v2/README.md` when the dataset is regenerated
(`haptic-click simulate --standard knobs-v2 --out datasets/knobs-v2 --force`).
Run: `python bench/calibrate_sim.py [--episodes 400]` (about 2 minutes per knob).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import haptic_click as hc
from haptic_click.store.fileio import atomic_write_text
from haptic_click.data.datasheet import calibration_lines
from haptic_click.data.standard import CALIBRATION_EPISODES, DEFAULT
from haptic_click.evaluate import calibrate_standard


def summary(cal: dict[str, dict]) -> dict[str, dict[str, str]]:
    """knob -> row -> "rate [95 % interval]" (with the timer's plan and the oracle's k)."""

    def cell(row: dict) -> str:
        lo, hi = row["ci95"]
        extra = (
            f" (hold {row['plan'][0]}, rotate {row['plan'][1]})"
            if "plan" in row
            else f" (k={row['k']})"
            if "k" in row
            else ""
        )
        return f"{100 * row['rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]{extra}"

    return {knob: {name: cell(row) for name, row in c.items()} for knob, c in cal.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=CALIBRATION_EPISODES, help="fresh episodes per knob")
    ap.add_argument(
        "--out", default=str(Path(__file__).parent / "results" / "calibration.json"), help="JSON file to write"
    )
    args = ap.parse_args()
    t0 = time.time()
    data = {knob: hc.load_standard(DEFAULT, knob) for knob in hc.sim.KNOBS}
    cal = calibrate_standard(data, n_episodes=args.episodes)
    print("\n".join(calibration_lines(cal)))
    print(f"wall time {time.time() - t0:.0f} s")
    atomic_write_text(
        Path(args.out),
        json.dumps(
            {
                "script": "bench/calibrate_sim.py",
                "dataset": DEFAULT,
                "calibration": summary(cal),
                "detail": [{"knob": k, **v} for k, v in cal.items()],
                "wall_time_s": time.time() - t0,
            },
            indent=1,
        ),
    )


if __name__ == "__main__":
    main()
