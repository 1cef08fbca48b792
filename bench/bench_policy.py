"""Benchmark: the closed-loop policy step and the wall time / memory of `haptic-click reproduce`.

Targets (2 CPU cores): policy step (filter update + Q) <= 1 ms
median; `reproduce --quick` <= 3 min, full `reproduce` <= 20 min; peak
memory <= 2 GB.

* policy step: `LatentQPolicy.act` (input checks, one online-filter update,
  one Q evaluation, the phase rule) on one core (`torch.set_num_threads(1)`),
  at the sizes `reproduce` uses, driven through recorded episodes of the
  standard dataset: per step for one episode (batch of 1), and per step of a
  batch of 200 episodes run in lock step (as `closed_loop` does);
* `reproduce --quick` (and the full run only with `--full`) as a subprocess
  of the installed console script into a temporary folder: wall time, peak
  memory from `resource.getrusage(RUSAGE_CHILDREN).ru_maxrss` (the largest
  single process of the tree: `reproduce` and its spawned knob workers), and
  the peak of the whole tree's summed RSS sampled from /proc every 0.2 s
  (the workers run at the same time, so their sum is the real footprint).

Prints the figures and writes `bench/results/policy.json` atomically; asserts
nothing (the machine may be shared: compare the medians, not single runs).
Run: ``python bench/bench_policy.py [--full] [--no-reproduce]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import torch

import haptic_click as hc
from haptic_click.models import LSTMPredictor, NonRecurrent
from haptic_click.control.policy import LatentQPolicy
from haptic_click.learn.qlearn import QConfig, QNetwork
from haptic_click.reproduce import ReproduceConfig
from haptic_click.store.fileio import atomic_write_text

TARGET_STEP_MS = 1.0
TARGET_QUICK_S = 180.0
TARGET_FULL_S = 1200.0
TARGET_PEAK_MB = 2048.0


def reproduce_models(obs_dim: int, n_actions: int) -> dict[str, torch.nn.Module]:
    """The representations at the sizes `reproduce` trains (untrained: the cost does not depend on weights)."""
    cfg = ReproduceConfig()
    return {
        "ours": cfg.ours_model(obs_dim, n_actions, seed=0),
        "lstm": LSTMPredictor(obs_dim, n_actions, hidden_dim=cfg.hidden_dim, seed=0),
        "non_recurrent": NonRecurrent(obs_dim, n_actions, latent_dim=cfg.latent_dim, hidden_dim=cfg.hidden_dim, seed=0),
    }


def time_single(policy: LatentQPolicy, data, episodes: int) -> np.ndarray:
    """Seconds of every `act` call, one episode at a time (batch of 1), over `episodes` recorded episodes."""
    times = []
    for i in range(episodes):
        frames = data.obs[i % len(data), : data.lengths[i % len(data)]]
        policy.reset(1)
        for frame in frames:
            t0 = time.perf_counter()
            policy.act(frame)
            times.append(time.perf_counter() - t0)
    return np.array(times)


def time_batch(policy: LatentQPolicy, data, batch: int, repeats: int) -> np.ndarray:
    """Seconds of every `act` call for `batch` episodes in lock step (recorded frames, padding after the end)."""
    idx = np.arange(batch) % len(data)
    obs = data.obs[idx]
    times = []
    for _ in range(repeats):
        policy.reset(batch)
        for t in range(obs.shape[1]):
            frame = obs[:, t]
            t0 = time.perf_counter()
            policy.act(frame)
            times.append(time.perf_counter() - t0)
    return np.array(times)


def summarise(times: np.ndarray, batch: int) -> dict[str, float]:
    ms = 1e3 * times
    return {
        "median_ms": float(np.median(ms)),
        "p10_ms": float(np.percentile(ms, 10)),
        "p90_ms": float(np.percentile(ms, 90)),
        "mean_ms": float(ms.mean()),
        "steps": int(len(ms)),
        "batch": batch,
        "median_us_per_episode_step": float(1e3 * np.median(ms) / batch),
    }


def bench_policy_step(episodes: int, batch: int, repeats: int) -> dict:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        data = hc.load_standard("knobs-v2", "stirrer")
        hidden = QConfig().hidden
        out = {}
        for name, model in reproduce_models(data.obs_dim, data.n_actions).items():
            policy = LatentQPolicy(model, QNetwork(model.feature_dim, model.n_actions, hidden), name=name)
            time_single(policy, data, 2)  # warm-up
            single = summarise(time_single(policy, data, episodes), 1)
            many = summarise(time_batch(policy, data, batch, repeats), batch)
            out[name] = {
                "single": single,
                f"batch_{batch}": many,
                "n_params": sum(p.numel() for p in model.parameters()) + sum(p.numel() for p in policy.q.parameters()),
            }
            print(
                f"policy step {name:14s} one episode: median {single['median_ms']:.3f} ms "
                f"(p90 {single['p90_ms']:.3f}, {single['steps']} steps)   batch {batch}: median "
                f"{many['median_ms']:.3f} ms per step = {many['median_us_per_episode_step']:.1f} us per "
                f"episode-step",
                flush=True,
            )
        return out
    finally:
        torch.set_num_threads(threads)


def _tree_rss_kib(root: int) -> int:
    """Summed VmRSS (KiB) of `root` and all its descendants, from /proc (0 if it is gone)."""
    total, todo, seen = 0, [root], set()
    while todo:
        pid = todo.pop()
        if pid in seen:
            continue
        seen.add(pid)
        try:
            with open(f"/proc/{pid}/status") as fh:
                for line in fh:
                    if line.startswith("VmRSS:"):
                        total += int(line.split()[1])
                        break
            for task in os.listdir(f"/proc/{pid}/task"):
                with open(f"/proc/{pid}/task/{task}/children") as fh:
                    todo.extend(int(c) for c in fh.read().split())
        except (FileNotFoundError, ProcessLookupError, PermissionError, ValueError):
            continue
    return total


def bench_reproduce(quick: bool, timeout: float) -> dict:
    """Run `haptic-click reproduce [--quick]` into a temporary folder; wall time and peak memory."""
    exe = shutil.which("haptic-click")
    if exe is None:
        raise SystemExit("the haptic-click console script is not installed")
    with tempfile.TemporaryDirectory(prefix="bench_reproduce_") as tmp:
        out = Path(tmp) / "out"
        cmd = [exe, "reproduce", *(["--quick"] if quick else []), "--out", str(out), "--quiet"]
        label = "reproduce --quick" if quick else "reproduce (full)"
        print(f"running {' '.join(cmd[1:])} ...", flush=True)
        peak = {"tree_kib": 0}
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        stop = threading.Event()

        def sample():
            while not stop.is_set():
                peak["tree_kib"] = max(peak["tree_kib"], _tree_rss_kib(proc.pid))
                stop.wait(0.2)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        try:
            stdout, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
        wall = time.perf_counter() - t0
        stop.set()
        sampler.join()
        children_max_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        result = {
            "command": " ".join(["haptic-click", *cmd[1:-3], "--out", "TMP", "--quiet"]),
            "returncode": proc.returncode,
            "wall_s": wall,
            "peak_rss_mb_children_max": children_max_kib / 1024,
            "peak_rss_mb_tree_sampled": peak["tree_kib"] / 1024,
        }
        if proc.returncode != 0:
            result["stderr_tail"] = stderr[-2000:]
        elif (out / "results.json").exists():
            res = json.loads((out / "results.json").read_text())
            result["reported_wall_time_s"] = res["wall_time_s"]
            result["config"] = {k: res["config"][k] for k in ("quick", "episodes", "knobs", "workers", "seeds")}
            result["success_rate"] = {
                knob: {row: s["rate"] for row, s in rows.items()} for knob, rows in res["success"].items()
            }
        print(
            f"{label}: exit {proc.returncode}, wall {wall:.1f} s, peak RSS {result['peak_rss_mb_children_max']:.0f} "
            f"MB (largest process) / {result['peak_rss_mb_tree_sampled']:.0f} MB (whole tree, sampled)",
            flush=True,
        )
        return result


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="also time the full `reproduce` (~20 min)")
    parser.add_argument("--no-reproduce", action="store_true", help="only the policy step")
    parser.add_argument("--episodes", type=int, default=40, help="recorded episodes timed one at a time")
    parser.add_argument("--batch", type=int, default=200, help="episodes of the lock-step batch")
    parser.add_argument("--repeats", type=int, default=3, help="passes over the batch")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "policy.json"))
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    report = {
        "benchmark": "policy",
        "targets": {
            "policy_step_ms": TARGET_STEP_MS,
            "reproduce_quick_s": TARGET_QUICK_S,
            "reproduce_full_s": TARGET_FULL_S,
            "peak_memory_mb": TARGET_PEAK_MB,
        },
        "policy_step": bench_policy_step(args.episodes, args.batch, args.repeats),
        "torch_threads_policy": 1,
    }
    if not args.no_reproduce:
        report["reproduce_quick"] = bench_reproduce(quick=True, timeout=3600)
        if args.full:
            report["reproduce_full"] = bench_reproduce(quick=False, timeout=4 * 3600)
    report.update(
        {
            "load_average": list(os.getloadavg()),
            "cpu_count": os.cpu_count(),
            "torch": torch.__version__,
            "numpy": np.__version__,
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "haptic_click": hc.__version__,
            "bench_wall_s": time.perf_counter() - t0,
        }
    )
    out = Path(args.out)
    atomic_write_text(out, json.dumps(report, indent=2) + "\n")
    print(f"load average {report['load_average']}; wrote {out}")
    return report


if __name__ == "__main__":
    main()
