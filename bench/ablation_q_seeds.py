"""How much does offline DQN depend on its own seed, and does averaging networks help?

For each (knob, seed): trains `ours` once as `reproduce` does (seed 0: knobs-v2; other seeds:
freshly collected data), then `--members` Q-networks that differ only in their seed
(member m: seed + 1000 m, `QConfig.ensemble`'s rule), runs each alone and their average
(`QEnsemble`) closed loop on 200 fresh evaluation episodes. Writes
`bench/results/q_seeds.json`; asserts nothing.

    python bench/ablation_q_seeds.py [--pairs fan:1 speaker:0 stirrer:1] [--members 5]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path


def run_pair(knob: str, seed: int, members: int, episodes: int) -> dict:
    import torch

    from haptic_click.control.closed_loop import closed_loop
    from haptic_click.control.policy import LatentQPolicy, plan_hold_steps
    from haptic_click.learn.qlearn import QEnsemble, train_q
    from haptic_click.reproduce import ReproduceConfig, build_models
    from haptic_click.data.standard import dataset_for_seed
    from haptic_click.learn.train import train_elbo

    torch.set_num_threads(1)
    t0 = time.time()
    cfg = ReproduceConfig.preset(False)
    data = dataset_for_seed(knob, seed)
    train, val = data.split(cfg.val_fraction, seed=seed)
    model = build_models(cfg, data.obs_dim, data.n_actions, seed)["ours"]
    train_elbo(model, train, val, cfg.ours_elbo(seed), progress=False)
    hold = plan_hold_steps(train)
    single = dataclasses.replace(cfg.q, ensemble=1)
    qs = [train_q(model, train, config=dataclasses.replace(single, seed=seed + 1000 * m), progress=False)[0]
          for m in range(members)]
    rate = lambda q: closed_loop(LatentQPolicy(model, q, hold_steps=hold), knob, episodes, seed=seed)["rate"]  # noqa: E731
    return {"knob": knob, "seed": seed, "single": [rate(q) for q in qs], "ensemble": rate(QEnsemble.of(qs)),
            "time_s": time.time() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", nargs="+", default=["fan:1", "speaker:0", "stirrer:1"], help="knob:seed")
    ap.add_argument("--members", type=int, default=5)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "q_seeds.json"))
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    t0 = time.time()
    runs = []
    for pair in args.pairs:
        knob, seed = pair.split(":")
        r = run_pair(knob, int(seed), args.members, args.episodes)
        singles = " ".join(f"{100 * x:.1f}" for x in r["single"])
        print(f"{knob} seed {seed}: single Q-networks {singles} %; their average {100 * r['ensemble']:.1f} %",
              flush=True)
        runs.append(r)
    atomic_write_text(Path(args.out), json.dumps({"script": "bench/ablation_q_seeds.py", "args": vars(args),
                                                  "runs": runs, "wall_time_s": time.time() - t0}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
