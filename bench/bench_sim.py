"""Benchmark: the simulator's step time, batched collection rate and the standard dataset, numba beside numpy.

Targets on one core: ``KnobEnv.step`` <= 50 µs median; ``BatchSim.step`` <= 2 µs per
episode-step at B=256; the vector env >= 100 000 env-steps/s at 256 envs;
``collect(100, 100)`` <= 0.1 s per knob; the kernel's first-call compile <= 10 s and
cached across processes; the standard dataset (3 knobs x 400 episodes) in <= 10 s.
Every figure is measured for the compiled kernel (the default, top-level keys)
and for the numpy reference (``numpy_*`` keys) in the same run:

- the median ``KnobEnv.step`` time (µs) over many steps of full episodes (one episode);
- the mean and median ``BatchSim.step`` time for a batch of 256 and their cost per episode-step (the
  fastest of 3 fresh batches; the slowest is kept too); the target is on the mean;
- ``collect`` rates (batched): simulated episodes per second and kept episodes per second;
- the wall time to build the standard dataset, ``collect`` called once per knob;
- ``collect(100, 100)`` per knob, and the vector env's env-steps per second at 256 envs;
- the kernel's first call (reset and one step) in a fresh process, with numba's cache
  emptied (compile) and filled (cached), each in a temporary ``NUMBA_CACHE_DIR``.

Prints them and writes ``bench/results/sim.json`` (atomic: temp file + ``os.replace``).
Asserts nothing; the machine may be shared, so the fastest repeats are reported as well.
Run: ``python bench/bench_sim.py [--steps 3000]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from haptic_click.store.fileio import atomic_write_text
import numba
from report import machine, run_timed, write_report

from haptic_click.data import collect
from haptic_click.sim import ENV_IDS, KNOBS, BatchSim, KnobEnv, KnobVectorEnv
from haptic_click.data.standard import DEFAULT, STANDARD

FIRST_CALL = """
import time
t0 = time.perf_counter()
import numpy as np
from haptic_click.sim import BatchSim
t1 = time.perf_counter()
sim = BatchSim("stirrer", [0], kernel="numba")
sim.reset()
sim.step(np.ones(1, dtype=np.int64))
print(time.perf_counter() - t1, t1 - t0)
"""


def time_env_step(knob: str, steps: int, kernel: str) -> dict[str, float]:
    """Median and fastest µs of ``KnobEnv.step`` over full hold-rotate-stop episodes."""
    spec = KNOBS[knob]
    rotate = int(round(np.mean(spec.success_window_deg()) / spec.rotation_speed_dps / 0.05))
    plan = [0] * 5 + [1] * rotate + [2] * 200
    env = KnobEnv(knob, kernel=kernel)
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
    return {
        "median_us": float(np.median(us)),
        "p10_us": float(np.percentile(us, 10)),
        "p90_us": float(np.percentile(us, 90)),
        "steps": steps,
        "episodes": seed + 1,
    }


def time_batch_step(knob: str, kernel: str, batch: int = 256, steps: int = 40, repeats: int = 3) -> dict[str, float]:
    """Median ms of one ``BatchSim.step`` for `batch` rotating episodes (the fastest of `repeats` fresh batches)."""
    medians, means = [], []
    for _ in range(repeats):
        sim = BatchSim(knob, list(range(batch)), max_steps=10 * steps, kernel=kernel)
        sim.reset()
        times = []
        for t in range(steps):
            start = time.perf_counter()
            sim.step(np.full(batch, 0 if t < 3 else 1))
            times.append(time.perf_counter() - start)
        medians.append(float(np.median(times)))
        means.append(float(np.mean(times)))
    ms, mean = 1e3 * min(medians), 1e3 * min(means)
    # the mean is the cost per step (the target's figure): the numpy reference draws its noise 16 reads
    # at once, so its median step draws none; the compiled step draws every step's itself
    return {
        "batch": batch,
        "repeats": repeats,
        "median_ms": ms,
        "mean_ms": mean,
        "median_ms_slowest_repeat": 1e3 * max(medians),
        "us_per_episode_step": 1e3 * ms / batch,
        "mean_us_per_episode_step": 1e3 * mean / batch,
    }


def time_collect(knob: str, n_success: int, n_failure: int, kernel: str, repeats: int = 1) -> dict[str, float]:
    """Wall seconds of ``collect`` (fastest of `repeats`) and its batched rates."""
    best, ds = np.inf, None
    old = os.environ.get("HAPTIC_CLICK_KERNEL")
    os.environ["HAPTIC_CLICK_KERNEL"] = kernel  # collect builds its own BatchSims
    try:
        for _ in range(repeats):
            start = time.perf_counter()
            ds = collect(knob, n_success, n_failure, seed=0, progress=False)
            best = min(best, time.perf_counter() - start)
    finally:
        if old is None:
            del os.environ["HAPTIC_CLICK_KERNEL"]
        else:
            os.environ["HAPTIC_CLICK_KERNEL"] = old
    run = int(ds.meta["episodes_run"])
    return {
        "seconds": best,
        "episodes_run": run,
        "episodes_kept": len(ds),
        "simulated_episodes_per_s": run / best,
        "kept_episodes_per_s": len(ds) / best,
        "mean_length": float(ds.lengths.mean()),
    }


def time_vector_env(knob: str, kernel: str, num_envs: int = 256, steps: int = 200) -> dict[str, float]:
    """Env-steps per second of `KnobVectorEnv` under the nominal plan with autoresets (fastest of 3 blocks)."""
    spec = KNOBS[knob]
    rotate = int(round(np.mean(spec.success_window_deg()) / spec.rotation_speed_dps / 0.05))
    env = KnobVectorEnv(num_envs, knob=knob, kernel=kernel)
    env.reset(seed=0)
    t = np.zeros(num_envs, dtype=np.int64)
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(steps):
            a = np.where(t < 5, 0, np.where(t < 5 + rotate, 1, 2))
            _, _, term, trunc, _ = env.step(a)
            t = np.where(term | trunc, -1, t) + 1
        best = min(best, time.perf_counter() - start)
    return {"num_envs": num_envs, "env_steps_per_s": num_envs * steps / best, "id": ENV_IDS[knob]}


def time_first_call(repeats: int = 2) -> dict[str, float]:
    """Seconds of the kernel's first reset + step in fresh processes: cache emptied, then filled."""
    cold, cached, imports = [], [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache}
            for out in (cold, cached):
                res = subprocess.run(
                    [sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True, check=True
                )
                first, imp = map(float, res.stdout.split())
                out.append(first)
                imports.append(imp)
    return {
        "compile_s": float(np.median(cold)),
        "cached_s": float(np.median(cached)),
        "import_s": float(np.median(imports)),
        "repeats": repeats,
    }


class SimClock:
    """Wall time spent inside the simulator's entry points (outermost calls only), while installed."""

    ENTRY = ((BatchSim, "__init__"), (BatchSim, "reset"), (BatchSim, "step"), (BatchSim, "reset_rows"))

    def __init__(self):
        self.seconds, self.calls, self._depth, self._saved = 0.0, 0, 0, []

    def _wrap(self, fn):
        def timed(*args, **kwargs):
            if self._depth:
                return fn(*args, **kwargs)
            self._depth += 1
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start
                self.calls += 1
                self._depth -= 1

        return timed

    def __enter__(self):
        for owner, name in self.ENTRY:
            fn = getattr(owner, name)
            self._saved.append((owner, name, fn))
            setattr(owner, name, self._wrap(fn))
        return self

    def __exit__(self, *exc):
        for owner, name, fn in self._saved:
            setattr(owner, name, fn)


def reproduce_share(knobs: list[str]) -> dict:
    """Share of a `reproduce --quick` run's wall time spent in the simulator (one process, `workers=1`).

    Every simulated episode of `reproduce` (data collection for seeds other than 0, the closed-loop
    evaluation of every row, the oracle and timer rows) goes through `BatchSim`; its constructor,
    `reset`, `step` and `reset_rows` are timed (outermost calls), the rest is training, Q-learning,
    the policies' steps and bookkeeping.
    """
    import torch

    from haptic_click.reproduce import ReproduceConfig, reproduce

    import threading

    torch.set_num_threads(1)
    cfg = ReproduceConfig.preset(quick=True, knobs=tuple(knobs), workers=1)
    finished = threading.Event()

    def report_running(clock, start):  # a running total, so a stopped run still tells its share so far
        while not finished.wait(60.0):
            wall = time.perf_counter() - start
            print(
                f"  ... {wall:.0f} s, {clock.seconds:.1f} s in the simulator ({100 * clock.seconds / wall:.2f} %)",
                flush=True,
            )

    with tempfile.TemporaryDirectory() as out, SimClock() as clock:
        start = time.perf_counter()
        threading.Thread(target=report_running, args=(clock, start), daemon=True).start()
        try:
            reproduce(cfg, Path(out) / "run", progress=False)
        finally:
            finished.set()
        wall = time.perf_counter() - start
    return {
        "knobs": knobs,
        "quick": True,
        "workers": 1,
        "wall_s": wall,
        "simulator_s": clock.seconds,
        "simulator_calls": clock.calls,
        "simulator_share": clock.seconds / wall,
        "kernel": os.environ.get("HAPTIC_CLICK_KERNEL", "numba"),
        "load_before": os.getloadavg(),
    }


def policy_step(episodes: int = 20) -> dict[str, float]:
    """`LatentQPolicy.act` of `ours` for one episode (batch of 1), as `bench_policy.py` times it."""
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_policy import bench_policy_step

    return bench_policy_step(episodes, batch=200, repeats=1)["ours"]["single"]


def measure(kernel: str, knobs: list[str], steps: int) -> dict:
    """Every timed figure for one kernel."""
    recipe = STANDARD[DEFAULT]
    ns, nf = recipe["n_success"], recipe["n_failure"]
    env_step = {k: time_env_step(k, steps, kernel) for k in knobs}
    batch_step = {k: time_batch_step(k, kernel) for k in knobs}
    start = time.perf_counter()
    per_knob = {k: time_collect(k, ns, nf, kernel) for k in knobs}
    dataset_s = time.perf_counter() - start
    small = {k: time_collect(k, 100, 100, kernel, repeats=3) for k in knobs}
    vector = {k: time_vector_env(k, kernel) for k in knobs}
    run = sum(c["episodes_run"] for c in per_knob.values())
    kept = sum(c["episodes_kept"] for c in per_knob.values())
    return {
        "env_step_median_us": float(np.median([env_step[k]["median_us"] for k in knobs])),
        "env_step": env_step,
        "batch_step": batch_step,
        "batch_step_us_per_episode_step": float(np.median([b["us_per_episode_step"] for b in batch_step.values()])),
        "batch_step_mean_us_per_episode_step": float(
            np.median([b["mean_us_per_episode_step"] for b in batch_step.values()])
        ),
        "collect_simulated_episodes_per_s": run / dataset_s,
        "collect_kept_episodes_per_s": kept / dataset_s,
        "dataset_3x200_s": dataset_s,
        "collect": per_knob,
        "collect_100_100": {k: {"seconds": c["seconds"], "episodes_run": c["episodes_run"]} for k, c in small.items()},
        "collect_100_100_max_s": max(c["seconds"] for c in small.values()),
        "vector_env": vector,
        "vector_env_steps_per_s": float(np.median([v["env_steps_per_s"] for v in vector.values()])),
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="KnobEnv steps timed per knob")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "sim.json"))
    parser.add_argument(
        "--reproduce-share",
        nargs="*",
        metavar="KNOB",
        choices=sorted(KNOBS),
        help="instead: time the simulator's share of `reproduce --quick` for these knobs "
        "(default all; one process) and add it to the results file",
    )
    args = parser.parse_args(argv)
    if args.reproduce_share is not None:
        share = reproduce_share(args.reproduce_share or sorted(KNOBS))
        print(
            f"reproduce --quick {share['knobs']} in one process: {share['wall_s']:.1f} s, "
            f"{share['simulator_s']:.1f} s in the simulator ({100 * share['simulator_share']:.1f} %)"
        )
        out = Path(args.out)
        report = json.loads(out.read_text()) if out.exists() else {}
        report["reproduce_share"] = share
        atomic_write_text(out, json.dumps(report, indent=2) + "\n")
        print(f"wrote {out}")
        return report

    knobs = sorted(KNOBS)
    load_start = os.getloadavg()
    first = time_first_call()
    BatchSim("stirrer", [0], kernel="numba").reset()  # this process: load the compiled kernel first
    res = {kernel: measure(kernel, knobs, args.steps) for kernel in ("numba", "numpy")}
    recipe = STANDARD[DEFAULT]
    ns, nf = recipe["n_success"], recipe["n_failure"]
    for kernel, r in res.items():
        print(f"--- kernel {kernel}")
        for k in knobs:
            e, b = r["env_step"][k], r["batch_step"][k]
            print(
                f"{k:8s} KnobEnv.step median {e['median_us']:.0f} µs (p10 {e['p10_us']:.0f})  "
                f"BatchSim.step B={b['batch']} {b['median_ms']:.2f} ms "
                f"({b['us_per_episode_step']:.2f} µs per episode-step)"
            )
        for k in knobs:
            c, s = r["collect"][k], r["collect_100_100"][k]
            print(
                f"{k:8s} collect({ns}, {nf}) {c['seconds']:.2f} s: {c['episodes_run']} episodes run "
                f"({c['simulated_episodes_per_s']:.0f}/s), {c['kept_episodes_per_s']:.0f} kept/s; "
                f"collect(100, 100) {s['seconds']:.3f} s; vector env 256: "
                f"{r['vector_env'][k]['env_steps_per_s']:.0f} env-steps/s"
            )
        print(f"KnobEnv.step median over knobs {r['env_step_median_us']:.0f} µs (target <= 50 µs)")
        print(
            f"BatchSim.step B=256 mean {r['batch_step_mean_us_per_episode_step']:.2f} µs per episode-step "
            f"(target <= 2; median {r['batch_step_us_per_episode_step']:.2f})"
        )
        print(f"vector env 256 envs {r['vector_env_steps_per_s']:.0f} env-steps/s (target >= 100000)")
        print(f"collect(100, 100) slowest knob {r['collect_100_100_max_s']:.3f} s (target <= 0.1 s)")
        print(
            f"collect: {r['collect_simulated_episodes_per_s']:.0f} simulated episodes/s, "
            f"{r['collect_kept_episodes_per_s']:.0f} kept/s"
        )
        print(f"standard dataset {DEFAULT} 3 x ({ns} + {nf}): {r['dataset_3x200_s']:.2f} s (target <= 10 s)")
    print(
        f"kernel first call in a fresh process: {first['compile_s']:.2f} s compiling (target <= 10 s), "
        f"{first['cached_s']:.2f} s from numba's cache (imports {first['import_s']:.2f} s)"
    )
    policy = policy_step()
    load_end = os.getloadavg()
    nb, npy = res["numba"], res["numpy"]
    rows = [
        ("KnobEnv.step median (µs)", "<= 50", "env_step_median_us", "{:.1f}"),
        ("BatchSim.step B=256, mean (µs per episode-step)", "<= 2", "batch_step_mean_us_per_episode_step", "{:.2f}"),
        ("BatchSim.step B=256, median (µs per episode-step)", "", "batch_step_us_per_episode_step", "{:.2f}"),
        ("vector env, 256 envs (env-steps/s)", ">= 100000", "vector_env_steps_per_s", "{:.0f}"),
        ("collect(100, 100), slowest knob (s)", "<= 0.1", "collect_100_100_max_s", "{:.3f}"),
        (f"standard dataset 3 x ({ns} + {nf}) (s)", "<= 10", "dataset_3x200_s", "{:.2f}"),
    ]
    print(f"\n{'figure':52s} {'target':>10s} {'numba':>10s} {'numpy':>10s}")
    for label, target, key, fmt in rows:
        print(f"{label:52s} {target:>10s} {fmt.format(nb[key]):>10s} {fmt.format(npy[key]):>10s}")
    print(
        f"{'first call: compile / cached (s)':52s} {'<= 10':>10s} "
        f"{first['compile_s']:>5.2f}/{first['cached_s']:.2f} {'-':>10s}"
    )
    print(f"{'policy step, one episode, median (ms; ours)':52s} {'<= 1':>10s} {policy['median_ms']:>10.3f} {'-':>10s}")
    print(f"load average (1, 5, 15 min) at start {load_start}, at end {load_end} on {os.cpu_count()} cores")
    report = {
        "benchmark": "simulator",
        "kernel": "numba",
        **nb,
        **{f"numpy_{k}": v for k, v in npy.items()},
        "speedup": {
            "env_step": npy["env_step_median_us"] / nb["env_step_median_us"],
            "batch_step": npy["batch_step_us_per_episode_step"] / nb["batch_step_us_per_episode_step"],
            "collect": nb["collect_simulated_episodes_per_s"] / npy["collect_simulated_episodes_per_s"],
            "vector_env": nb["vector_env_steps_per_s"] / npy["vector_env_steps_per_s"],
        },
        "first_call": first,
        "policy_step_ours_single": policy,
        "load_average_start": load_start,
        "load_average_end": load_end,
        "note": "2 cores shared with other engineers' jobs: see the load averages; medians of repeats",
        "target_env_step_us": 50.0,
        "target_batch_step_us_per_episode_step": 2.0,
        "target_vector_env_steps_per_s": 100000.0,
        "target_collect_100_100_s": 0.1,
        "target_compile_s": 10.0,
        "target_dataset_s": 10.0,
        **machine(numpy=np.__version__, numba=numba.__version__),
    }
    return write_report(args.out, report)


if __name__ == "__main__":
    run_timed(main)
