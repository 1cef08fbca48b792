"""What limits the learned policy: the state it reads, or the Q-learning on top of it?

For each knob of a `reproduce` run folder (its `ours` model and Q-network), runs closed loop on
fresh episodes of the "tune" stream (never the ones `reproduce` reports):

- `ours`: the run's own policy (Q on ours' state);
- `probe on ours' state`: stop at the first rotating step where a logistic probe of "clicked yet",
  fitted on the training split's rotating frames **with the simulator's labels**, says > 0.5.
  A diagnostic, not a policy: it tells how well a linear read-out of the state could time the
  stop if it were told where the click is;
- `probe on the recognition LSTM`: the same on the recognition network's observation-LSTM state
  (and beside ours' mean), to see whether the click is lost in the latent or earlier;
- `GRU on raw frames`: a recurrent click detector trained on the frames and their changes with
  the simulator's labels (the same training split): what the frames themselves allow with this
  much data. Also a diagnostic. `--gru-hidden` sets its width; `--gru-episodes N` adds a row
  trained instead on N freshly collected labelled episodes (N/2 successes, N/2 failures, seeds
  never used by the dataset or the tune stream): what more data would allow.

Each detector stops where its probability first exceeds 0.5, 0.8 and 0.95 (all reported: one false
alarm ends an episode, so the best threshold is above 0.5). Every row also gives its stop's delay
after the click (mean and std over the episodes that clicked, as `reproduce`'s stop delays): how
soon the frames let a detector told the click in training be sure of it.

The gap between `ours` and the probes is Q-learning's; the gap between the probes and the GRU is
the representation's. Prints a table and writes JSON (`--out`); asserts nothing.

    python bench/diagnose_click.py RUN [--knobs speaker] [--seed 0] [--episodes 400] [--gru-hidden 64]
        [--gru-episodes 4000]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


class ScorePolicy:
    """Hold, rotate, stop at the first rotating step whose score exceeds `threshold`.

    Args:
        features: ``(obs [n, D], phase [n]) -> [n, F]`` online features; called once per step.
        reset_features: ``n -> None``, starts the feature extractor for `n` episodes.
        score: ``[n, F] -> [n]`` probability-like score.
        hold: steps held before rotating.
    """

    def __init__(self, features, reset_features, score, hold: int, threshold: float = 0.5):
        self.features, self.reset_features, self.score = features, reset_features, score
        self.hold, self.threshold = hold, threshold
        self.reset()

    def reset(self, n: int = 1) -> None:
        self.n, self.t, self.phase = n, 0, np.zeros(n, np.int64)
        self.reset_features(n)

    def act(self, obs):
        f = self.features(np.asarray(obs, np.float32).reshape(self.n, -1), self.phase)
        self.t += 1
        p = self.score(f)
        a = np.where(self.t <= self.hold, 0, np.where((self.phase >= 1) & (p > self.threshold), 2, 1))
        self.phase = np.maximum(a, self.phase)
        return self.phase.copy()


class FilterFeatures:
    """Online features of a `HapticPOMDP`: its state mean, or its observation-LSTM state ``h``."""

    def __init__(self, model, kind: str):
        self.model, self.kind = model, kind

    def reset(self, n: int) -> None:
        self.filter = self.model.filter(n)

    def __call__(self, obs, phase):
        import torch

        with torch.no_grad():
            mean = self.filter.step(torch.from_numpy(obs), torch.from_numpy(phase))
            if self.kind == "mean":
                return mean.numpy()
            h = self.filter.state.obs[0].reshape(self.filter.batch_size, -1)
            return torch.cat([mean, h], -1).numpy()


def offline_features(model, data, kind: str) -> np.ndarray:
    """[N, T, F] features of every recorded step, through the online filter."""
    f = FilterFeatures(model, kind)
    f.reset(len(data))
    return np.stack([f(data.obs[:, t], data.actions[:, t]) for t in range(data.padded_length)], 1)


class GRUDetector:
    """A supervised click detector on ``[o_t, o_t - o_{t-1}]`` (diagnostic only)."""

    def __init__(self, obs_dim: int, hidden: int = 64, seed: int = 0):
        import torch

        torch.manual_seed(seed)
        self.gru = torch.nn.GRU(2 * obs_dim, hidden, batch_first=True)
        self.out = torch.nn.Linear(hidden, 1)

    def logits(self, x, h=None):
        z, h = self.gru(x, h)
        return self.out(z).squeeze(-1), h

    def fit(self, data, labels: np.ndarray, mask: np.ndarray, epochs: int = 60, seed: int = 0) -> "GRUDetector":
        import torch

        obs = torch.as_tensor(data.obs)
        x = torch.cat([obs, torch.diff(obs, dim=1, prepend=obs[:, :1])], -1)
        y, m = torch.as_tensor(labels).float(), torch.as_tensor(mask).float()
        params = list(self.gru.parameters()) + list(self.out.parameters())
        opt = torch.optim.Adam(params, 3e-3)
        gen = torch.Generator().manual_seed(seed)
        for _ in range(epochs):
            perm = torch.randperm(len(x), generator=gen)
            for i in range(0, len(x), 64):
                b = perm[i : i + 64]
                lg, _ = self.logits(x[b])
                bce = torch.nn.functional.binary_cross_entropy_with_logits(lg, y[b], reduction="none")
                loss = (bce * m[b]).sum() / m[b].sum().clamp(min=1)
                opt.zero_grad()
                loss.backward()
                opt.step()
        return self

    def reset(self, n: int) -> None:
        self.h, self.prev = None, None

    def __call__(self, obs, phase):
        import torch

        o = torch.from_numpy(obs)[:, None]
        d = o - (self.prev if self.prev is not None else o)
        self.prev = o
        with torch.no_grad():
            lg, self.h = self.logits(torch.cat([o, d], -1), self.h)
        return torch.sigmoid(lg[:, 0]).numpy()[:, None]


def diagnose(run: Path, knob: str, seed: int, episodes: int, gru_hidden: int = 64, gru_episodes: int = 0) -> dict:
    import torch

    from haptic_click.store.checkpoint import load_checkpoint, load_q
    from haptic_click.control.closed_loop import closed_loop
    from haptic_click.evaluate.latent import clicked_state, fit_probe
    from haptic_click.control.policy import LatentQPolicy, plan_hold_steps
    from haptic_click.reproduce.pipeline import run_split

    torch.set_num_threads(1)
    folder = run / f"seed_{seed}" / knob
    train, _ = run_split(run, knob, seed)
    model = load_checkpoint(folder / "ours.pt").eval()
    q = load_q(folder / "q_ours.pt")
    hold = plan_hold_steps(train)
    labels = clicked_state(train)
    rotating = train.mask & (train.actions == 1)
    score = lambda policy: closed_loop(policy, knob, episodes, seed=seed, stream="tune")  # noqa: E731
    rows = {"ours": score(LatentQPolicy(model, q, hold_steps=hold))}
    detectors = {}
    for kind, name in (("mean", "probe on ours' state"), ("mean+h", "probe on ours' state + recognition LSTM")):
        feats = offline_features(model, train, kind)
        probe = fit_probe(feats[rotating], labels[rotating].astype(int), kind="classification", seed=seed)
        online = FilterFeatures(model, kind)
        detectors[name] = (online, online.reset, lambda f, p=probe: p.predict_proba(f)[:, 1])
    gru = GRUDetector(train.obs_dim, hidden=gru_hidden, seed=seed).fit(train, labels, rotating, seed=seed)
    detectors["GRU on raw frames"] = (gru, gru.reset, lambda f: f[:, 0])
    if gru_episodes:
        from haptic_click.data import collect

        more = collect(knob, gru_episodes // 2, gru_episodes // 2, seed=GRU_DATA_SEED + seed, progress=False)
        epochs = max(15, round(60 * len(train) / len(more)))  # the sequences 60 epochs of `train` see, >= 15 epochs
        big = GRUDetector(more.obs_dim, hidden=gru_hidden, seed=seed).fit(
            more, clicked_state(more), more.mask & (more.actions == 1), epochs=epochs, seed=seed
        )
        detectors[f"GRU on raw frames, {len(more)} episodes"] = (big, big.reset, lambda f: f[:, 0])
    for name, (features, reset, prob) in detectors.items():
        for threshold in THRESHOLDS:  # a stop needs confidence: the first false alarm ends the episode
            rows[f"{name}, p > {threshold}"] = score(ScorePolicy(features, reset, prob, hold, threshold))
    keep = ("rate", "ci95", "failures", "timing")  # timing: the stop's delay after the click (s)
    return {name: {k: r[k] for k in keep} for name, r in rows.items()}


GRU_DATA_SEED = 900_000
"""Dataset seed (plus the run's seed) of `--gru-episodes`' extra data: far from the experiments' seeds."""

THRESHOLDS = (0.5, 0.8, 0.95)
"""Probabilities of "clicked yet" at which the diagnostic detectors stop (each is reported)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a reproduce output folder (holds seed_<s>/<knob>/ours.pt, q_ours.pt)")
    ap.add_argument("--knobs", nargs="+", default=["stirrer", "speaker", "fan"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=400)
    ap.add_argument("--gru-hidden", type=int, default=64, help="width of the GRU click detector")
    ap.add_argument("--gru-episodes", type=int, default=0, help="also train a GRU on this many fresh labelled episodes")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "diagnose_click.json")
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    t0 = time.time()
    out = {}
    for knob in args.knobs:
        out[knob] = diagnose(args.run, knob, args.seed, args.episodes, args.gru_hidden, args.gru_episodes)
        for name, r in out[knob].items():
            print(
                f"{knob:8s} {name:52s} {100 * r['rate']:5.1f} %  [{100 * r['ci95'][0]:.1f}, "
                f"{100 * r['ci95'][1]:.1f}]  stop {r['timing']['mean_s']:.3f} ± {r['timing']['std_s']:.3f} s after "
                f"the click  {r['failures']}",
                flush=True,
            )
    atomic_write_text(
        args.out,
        json.dumps(
            {
                "script": "bench/diagnose_click.py",
                "run": str(args.run),
                "args": {k: str(v) for k, v in vars(args).items()},
                "results": out,
                "wall_time_s": time.time() - t0,
            },
            indent=1,
        ),
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
