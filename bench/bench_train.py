"""Benchmark: one training epoch of each model over 400 sequences (~60 steps, D=44).

Target: one ELBO epoch over 400 sequences in <= 2 s on 2 CPU cores.
Also times one online filter step (batch of 1 and of 200 episodes), the
representation half of a policy step, and Q-learning on each model's states as
`reproduce` runs it (its `QConfig`: five networks trained jointly, with exploration; one
torch thread, as in `reproduce`'s workers). Prints the figures and writes them to
``bench/results/train.json`` (atomic). Asserts nothing; the machine may be
shared, so both the median and the fastest epoch are reported.
Run: ``python bench/bench_train.py [--epochs 4]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import time
from pathlib import Path

import numpy as np
import torch

from haptic_click.models import HapticPOMDP, LSTMPredictor, NonRecurrent
from haptic_click.learn.train import ELBOConfig, train_elbo
from report import machine, run_timed, write_report

N_SEQ, MEAN_LEN, OBS_DIM, N_ACTIONS = 400, 60, 44, 3


def synthetic_data(seed: int = 0) -> dict[str, torch.Tensor]:
    """Padded batch dict of smooth random sequences with lengths 40..80."""
    rng = np.random.default_rng(seed)
    lengths = rng.integers(MEAN_LEN - 20, MEAN_LEN + 21, size=N_SEQ)
    t_max = int(lengths.max())
    obs = np.cumsum(rng.normal(0, 0.05, (N_SEQ, t_max, OBS_DIM)), axis=1).clip(-1, 1)
    steps = np.arange(t_max)[None]
    switch = rng.integers(5, 30, size=(N_SEQ, 1))
    actions = np.where(steps < switch, 0, np.where(steps < lengths[:, None] - 5, 1, 2))
    rewards = rng.integers(-1, 2, size=(N_SEQ, t_max))
    mask = steps < lengths[:, None]
    obs = np.where(mask[..., None], obs, 0.0)
    return {
        "obs": torch.as_tensor(obs, dtype=torch.float32),
        "actions": torch.as_tensor(actions, dtype=torch.int64),
        "rewards": torch.as_tensor(rewards, dtype=torch.int64),
        "mask": torch.as_tensor(mask),
    }


def time_epochs(model, data, epochs: int) -> dict[str, float]:
    """Epoch times of ``train_elbo`` (the first epoch is a warm-up when epochs > 1)."""
    cfg = ELBOConfig(epochs=epochs, seed=0)
    history = train_elbo(model, data, config=cfg, progress=False)
    times = history["time_s"][1:] or history["time_s"]
    epoch_s = float(np.median(times))
    return {
        "epoch_s": epoch_s,
        "epoch_s_min": float(min(times)),
        "sequences_per_s": N_SEQ / epoch_s,
        "steps_per_s": int(data["mask"].sum()) / epoch_s,
        "batch_size": cfg.batch_size,
        "n_params": sum(p.numel() for p in model.parameters()),
    }


def time_q(model, data: dict[str, torch.Tensor], iterations: int) -> dict[str, float]:
    """CPU seconds of `train_q` with `reproduce`'s Q settings for `iterations`, at one torch thread."""
    from haptic_click.data import HapticDataset
    from haptic_click.learn.qlearn import train_q
    from haptic_click.reproduce import ReproduceConfig

    lengths = data["mask"].sum(1).tolist()
    ds = HapticDataset.from_arrays(
        [data["obs"][i, :n].numpy() for i, n in enumerate(lengths)],
        [data["actions"][i, :n].numpy() for i, n in enumerate(lengths)],
        [data["rewards"][i, :n].numpy() for i, n in enumerate(lengths)],
        success=np.arange(len(lengths)) % 2 == 0,
        n_actions=N_ACTIONS,
    )
    cfg = dataclasses.replace(ReproduceConfig().q, iterations=iterations)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        start = time.process_time()
        train_q(model, ds, explore=True, config=cfg, progress=False)
        cpu = time.process_time() - start
    finally:
        torch.set_num_threads(threads)
    return {"q_cpu_s": cpu, "q_iterations": iterations, "q_ms_per_iteration": 1e3 * cpu / iterations}


def time_filter(model, batch: int, steps: int = 200) -> float:
    """Median milliseconds of one ``filter(batch).step``."""
    filt = model.filter(batch)
    obs, act = torch.zeros(batch, OBS_DIM), torch.zeros(batch, dtype=torch.long)
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        filt.step(obs, act)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=4)
    parser.add_argument("--q-iterations", type=int, default=50, help="Q-learning iterations timed per model")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "train.json"))
    args = parser.parse_args(argv)

    data = synthetic_data()
    models = {
        "ours": HapticPOMDP(OBS_DIM, N_ACTIONS),
        "lstm": LSTMPredictor(OBS_DIM, N_ACTIONS),
        "non_recurrent": NonRecurrent(OBS_DIM, N_ACTIONS),
    }
    results = {}
    for name, model in models.items():
        r = results[name] = time_epochs(model, data, args.epochs)
        r["filter_step_ms_b1"] = time_filter(model, 1)
        r["filter_step_ms_b200"] = time_filter(model, 200)
        r.update(time_q(model, data, args.q_iterations))
        print(
            f"{name:14s} epoch {r['epoch_s']:.3f} s (min {r['epoch_s_min']:.3f})  "
            f"{r['sequences_per_s']:.0f} seq/s  filter step {r['filter_step_ms_b1']:.3f} ms "
            f"(B=200: {r['filter_step_ms_b200']:.3f} ms)  {r['n_params']} params  "
            f"Q-learning {r['q_ms_per_iteration']:.0f} ms/iteration"
        )
    peak_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB -> MiB (Linux)
    report = {
        "benchmark": "train_epoch",
        "n_sequences": N_SEQ,
        "mean_length": float(data["mask"].sum(1).float().mean()),
        "obs_dim": OBS_DIM,
        "epochs_timed": args.epochs,
        "models": results,
        "target_epoch_s": 2.0,
        "peak_rss_mib": peak_rss,
        "torch_threads": torch.get_num_threads(),
        **machine(torch=torch.__version__),
    }
    print(f"peak RSS {peak_rss:.0f} MiB (whole process, ru_maxrss)")
    return write_report(args.out, report)


if __name__ == "__main__":
    run_timed(main)
