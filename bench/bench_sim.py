"""Benchmark: the simulator's step time, batched collection rate and the standard dataset.

Targets on 2 CPU cores: ``env.step`` <= 100 µs median; the standard dataset
(3 knobs x 200 episodes) generated in <= 10 s; the standard dataset's own recipe is timed. Figures:

- the median ``KnobEnv.step`` time (µs) over many steps of full episodes (one episode);
- the median ``BatchSim.step`` time for a batch of 256 and its cost per episode-step;
- ``collect`` rates (batched): simulated episodes per second and kept episodes per second;
- the wall time to build the standard dataset, ``collect`` called once per knob.

Prints them and writes ``bench/results/sim.json`` (atomic: temp file + ``os.replace``).
Asserts nothing; the machine may be shared, so the fastest repeats are reported as well.
Run: ``python bench/bench_sim.py [--steps 3000]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from haptic_click.fileio import atomic_write_text
from haptic_click.sim import KNOBS, BatchSim, KnobEnv, collect
from haptic_click.standard import DEFAULT, STANDARD


def time_env_step(knob: str, steps: int) -> dict[str, float]:
    """Median and fastest µs of ``KnobEnv.step`` over full hold-rotate-stop episodes."""
    spec = KNOBS[knob]
    rotate = int(round(np.mean(spec.success_window_deg()) / spec.rotation_speed_dps / 0.05))
    plan = [0] * 5 + [1] * rotate + [2] * 200
    env = KnobEnv(knob)
    times, seed, t = [], 0, 0
    env.reset(seed=seed)
    while len(times) < steps:
        start = time.perf_counter()
        _, _, term, trunc, _ = env.step(plan[t])
        times.append(time.perf_counter() - start)
        t += 1
        if term or trunc:
            seed, t = seed + 1, 0
            env.reset(seed=seed)
    us = 1e6 * np.asarray(times)
    return {"median_us": float(np.median(us)), "p10_us": float(np.percentile(us, 10)),
            "p90_us": float(np.percentile(us, 90)), "steps": steps, "episodes": seed + 1}


def time_batch_step(knob: str, batch: int = 256, steps: int = 40) -> dict[str, float]:
    """Median ms of one ``BatchSim.step`` for `batch` rotating episodes."""
    sim = BatchSim(knob, list(range(batch)), max_steps=10 * steps)
    sim.reset()
    times = []
    for t in range(steps):
        start = time.perf_counter()
        sim.step(np.full(batch, 0 if t < 3 else 1))
        times.append(time.perf_counter() - start)
    ms = 1e3 * float(np.median(times))
    return {"batch": batch, "median_ms": ms, "us_per_episode_step": 1e3 * ms / batch}


def time_collect(knob: str, n_success: int, n_failure: int, repeats: int = 1) -> dict[str, float]:
    """Wall seconds of ``collect`` (fastest of `repeats`) and its batched rates."""
    best, ds = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        ds = collect(knob, n_success, n_failure, seed=0, progress=False)
        best = min(best, time.perf_counter() - start)
    run = int(ds.meta["episodes_run"])
    return {"seconds": best, "episodes_run": run, "episodes_kept": len(ds),
            "simulated_episodes_per_s": run / best, "kept_episodes_per_s": len(ds) / best,
            "mean_length": float(ds.lengths.mean())}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="KnobEnv steps timed per knob")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "sim.json"))
    args = parser.parse_args(argv)

    knobs = sorted(KNOBS)
    env_step = {k: time_env_step(k, args.steps) for k in knobs}
    batch_step = {k: time_batch_step(k) for k in knobs}
    for k in knobs:
        e, b = env_step[k], batch_step[k]
        print(f"{k:8s} KnobEnv.step median {e['median_us']:.0f} µs (p10 {e['p10_us']:.0f})  "
              f"BatchSim.step B={b['batch']} {b['median_ms']:.2f} ms "
              f"({b['us_per_episode_step']:.1f} µs per episode-step)")

    # the standard dataset: 3 knobs x (n successes + n failures) as its recipe says, collect per knob
    recipe = STANDARD[DEFAULT]
    ns, nf = recipe["n_success"], recipe["n_failure"]
    start = time.perf_counter()
    per_knob = {k: time_collect(k, ns, nf) for k in knobs}
    dataset_s = time.perf_counter() - start
    for k in knobs:
        c = per_knob[k]
        print(f"{k:8s} collect({ns}, {nf}) {c['seconds']:.2f} s: {c['episodes_run']} episodes run "
              f"({c['simulated_episodes_per_s']:.0f}/s), {c['kept_episodes_per_s']:.0f} kept/s")
    run = sum(c["episodes_run"] for c in per_knob.values())
    kept = sum(c["episodes_kept"] for c in per_knob.values())
    env_median = float(np.median([env_step[k]["median_us"] for k in knobs]))
    print(f"KnobEnv.step median over knobs {env_median:.0f} µs (target <= 100 µs)")
    print(f"collect: {run / dataset_s:.0f} simulated episodes/s, {kept / dataset_s:.0f} kept/s")
    print(f"standard dataset {DEFAULT} 3 x ({ns} + {nf}): {dataset_s:.2f} s (target <= 10 s for 3 x 200 episodes)")

    report = {
        "benchmark": "simulator",
        "env_step_median_us": env_median,
        "env_step": env_step,
        "batch_step": batch_step,
        "collect_simulated_episodes_per_s": run / dataset_s,
        "collect_kept_episodes_per_s": kept / dataset_s,
        "dataset_3x200_s": dataset_s,
        "collect": per_knob,
        "target_env_step_us": 100.0,
        "target_dataset_s": 10.0,
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }
    out = Path(args.out)
    atomic_write_text(out, json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")
    return report


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"total {time.perf_counter() - t0:.1f} s")
