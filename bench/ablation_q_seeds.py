"""How much does offline DQN depend on its own seed, and does averaging networks help?

For each (knob, seed): trains `ours` once as `reproduce` does (seed 0: knobs-v2; other seeds:
freshly collected data; `--quick`: the quick run's budget), then `--members` Q-networks that differ
only in their seed (member m: seed + 1000 m, `QConfig.ensemble`'s rule), runs each alone, their
average (`QEnsemble`, "independent" training) and one jointly trained ensemble of as many members
(`ensemble_training="joint"`) closed loop on 200 fresh episodes of the "tune" stream (never the
episodes `reproduce` reports), with the Q-learning time of each. Writes
`bench/results/q_seeds.json` (`--out`); asserts nothing.

    python bench/ablation_q_seeds.py [--pairs fan:1 speaker:0 stirrer:1] [--members 5] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path


def run_pair(knob: str, seed: int, members: int, episodes: int, quick: bool, stream: str) -> dict:
    import torch

    from haptic_click.control.closed_loop import closed_loop
    from haptic_click.control.policy import LatentQPolicy, plan_hold_steps
    from haptic_click.learn.qlearn import QEnsemble, train_q
    from haptic_click.reproduce import ReproduceConfig, build_models
    from haptic_click.data.standard import dataset_for_seed
    from haptic_click.learn.train import train_elbo

    torch.set_num_threads(1)
    t0 = time.time()
    cfg = ReproduceConfig.preset(quick, data_episodes=None)  # the standard data, with its epochs
    data = dataset_for_seed(knob, seed)
    train, val = data.split(cfg.val_fraction, seed=seed)
    model = build_models(cfg, data.obs_dim, data.n_actions, seed)["ours"]
    train_elbo(model, train, val, cfg.ours_elbo(seed, knob), progress=False)
    hold = plan_hold_steps(train)
    t_elbo = time.time() - t0
    single = dataclasses.replace(cfg.q, ensemble=1, seed=seed)
    qs, t_single = [], []
    for m in range(members):
        t = time.time()
        qs.append(train_q(model, train, config=dataclasses.replace(single, seed=seed + 1000 * m), progress=False)[0])
        t_single.append(time.time() - t)
    t = time.time()
    joint = train_q(
        model, train, config=dataclasses.replace(single, ensemble=members, ensemble_training="joint"), progress=False
    )[0]
    t_joint = time.time() - t

    def rate(q):
        policy = LatentQPolicy(model, q, hold_steps=hold)
        return closed_loop(policy, knob, episodes, seed=seed, stream=stream)["rate"]

    return {
        "knob": knob,
        "seed": seed,
        "quick": quick,
        "stream": stream,
        "single": [rate(q) for q in qs],
        "ensemble": rate(QEnsemble.of(qs)),
        "joint": rate(joint),
        "elbo_s": t_elbo,
        "q_single_s": t_single,
        "q_joint_s": t_joint,
        "time_s": time.time() - t0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", nargs="+", default=["fan:1", "speaker:0", "stirrer:1"], help="knob:seed")
    ap.add_argument("--members", type=int, default=5)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="the quick run's ELBO and Q budgets")
    ap.add_argument(
        "--stream",
        default="tune",
        choices=["tune", "evaluate"],
        help="episodes to score on (tune: never the ones reproduce reports)",
    )
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "q_seeds.json"))
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    t0 = time.time()
    runs = []
    for pair in args.pairs:
        knob, seed = pair.split(":")
        r = run_pair(knob, int(seed), args.members, args.episodes, args.quick, args.stream)
        singles = " ".join(f"{100 * x:.1f}" for x in r["single"])
        print(
            f"{knob} seed {seed}: single Q-networks {singles} % ({sum(r['q_single_s']):.0f} s in all); their "
            f"average {100 * r['ensemble']:.1f} %; joint ensemble {100 * r['joint']:.1f} % "
            f"({r['q_joint_s']:.0f} s)",
            flush=True,
        )
        runs.append(r)
    atomic_write_text(
        Path(args.out),
        json.dumps(
            {"script": "bench/ablation_q_seeds.py", "args": vars(args), "runs": runs, "wall_time_s": time.time() - t0},
            indent=1,
        ),
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
