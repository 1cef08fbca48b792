"""Prototype, measured and not adopted: ours with a deterministic memory in its prior (issue 11).

The question: does ours fall behind the LSTM predictor at 5 and 10 steps (Table I) because its
only memory is a 16-number stochastic state, where the LSTM carries 256 deterministic numbers
(the deterministic path of PlaNet's RSSM)? `MemoryPOMDP` is `HapticPOMDP` with a GRU memory
``h_t = GRU(h_{t-1}, [s_{t-1}, a_t])`` read by the transition, ``p(s_t | s_{t-1}, a_t, h_t)``,
and optionally by the decoder, ``p(o_t | s_t, h_t, o_{t-1})``; during training the memory runs
over the posterior samples, in `predict` over the posterior means and then the rollout's own
states. Its multi-step loss repeats `haptic_click.models.elbo._overshoot_frames` ("l2") with the
memory advanced along each rollout. Only the ELBO and `predict` exist here (no online filter,
no Q-learning): it measures prediction and the "clicked yet" probe, nothing closed loop.

Trained as `reproduce`'s full run trains ours (the quick preset at the full run's steps: the
data, split, epochs and helpers of `bench/ablation_quick.py` with
``ours_epochs=4,elbo.epochs=10``), so its numbers sit beside the full run's per-seed ours and
LSTM. Prints one JSON line per run and writes `bench/results/prototype_memory_prior.json`;
asserts nothing.

    python bench/prototype_memory_prior.py [--knob speaker] [--seeds 0 1 2] [--memory 64]
        [--decoder-memory]
"""

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import torch
from torch import nn

import haptic_click as hc
from haptic_click.models import HapticPOMDP
from haptic_click.models.base import batch_mask, check_horizons, future_actions, seeded_init
from haptic_click.models.elbo import ELBOOptions, _starts, sequence_elbo
from haptic_click.models.gaussian import standard_normal
from haptic_click.models.generative import ObservationModel, TransitionModel
from haptic_click.models.pomdp import previous_frames

sys.path.insert(0, str(Path(__file__).resolve().parent))  # ablation_quick's configure


class MemoryPOMDP(HapticPOMDP):
    """`HapticPOMDP` with a GRU memory of width `memory_dim` in its prior (see the module)."""

    def __init__(self, memory_dim=64, decoder_memory=False, **kw):
        super().__init__(**kw)
        self.decoder_memory = decoder_memory
        self.memory_dim = memory_dim
        S, A, H = self.latent_dim, self.n_actions, kw.get("hidden_dim", 128)
        with seeded_init(kw.get("seed", 0) + 7):
            self.memory = nn.GRU(S + A, memory_dim, batch_first=True)
            self.transition = TransitionModel(S, A + memory_dim, H, 0.0, True)
            if decoder_memory:
                self.observation = ObservationModel(
                    S + memory_dim, self.obs_dim, H, 0.0, context_dim=self.obs_dim, zero_init_mean=True
                )

    def _cell(self, x, h):
        g = self.memory
        return torch.gru_cell(x, h, g.weight_ih_l0, g.weight_hh_l0, g.bias_ih_l0, g.bias_hh_l0)

    def _memory_seq(self, states, a1h):
        """h_t for every t: h_0 = 0 (s_1 has no prior transition), h_t from s_<t, a_<=t."""
        b = states.shape[0]
        out, _ = self.memory(torch.cat([states[:, :-1], a1h[:, 1:]], -1))
        return torch.cat([states.new_zeros(b, 1, self.memory_dim), out], 1)

    def elbo(self, batch, generator=None, options=None, noise=None):
        obs = self.obs_tensor(batch["obs"])
        a1h = self.embed_actions(batch["actions"])
        q_mean, q_std, _ = self.recognition(self.recognition_inputs(obs, previous_frames(obs)), a1h)
        prev = previous_frames(obs)
        target = obs - prev
        if noise is None:
            noise = standard_normal(tuple(q_mean.shape), generator, q_mean)
        states = q_mean + q_std * noise
        H = self._memory_seq(states, a1h)
        aug = torch.cat([a1h, H], -1)

        options = options or ELBOOptions()
        one = dataclasses.replace(options, overshoot_horizon=0)

        def obs_log_prob(x, s):
            return self.observation.log_prob(x, torch.cat([s, H], -1) if self.decoder_memory else s, prev)

        terms = sequence_elbo(
            q_mean,
            q_std,
            target,
            aug,
            batch_mask(batch),
            self.transition,
            obs_log_prob,
            self.reward.log_prob,
            batch["rewards"],
            noise,
            generator,
            one,
            self.decode_dist,
            obs,
        )
        over = self._overshoot(states, H, obs, a1h, batch_mask(batch), options, generator)
        terms["overshoot_loglik"] = over
        terms["objective"] = terms["objective"] + options.overshoot_weight * over
        return terms

    def _overshoot(self, states, H, frames, a1h, mask, opts, generator):
        b, t, d = frames.shape
        K = int(opts.overshoot_horizon)
        if K < 1:
            return states.new_zeros(b)
        a_pad = torch.cat([a1h, a1h[:, -1:].expand(b, K, -1)], 1)
        o_pad = torch.cat([frames, frames.new_zeros(b, K, d)], 1)
        m_pad = torch.cat([mask, mask.new_zeros(b, K)], 1)
        starts, scale = _starts(b, t, opts.overshoot_starts, generator, states.device)

        def at(x, k):
            if starts is None:
                return x[:, k : k + t]
            return x.gather(1, (starts + k).unsqueeze(-1).expand(-1, -1, x.shape[-1]))

        z, h = at(states, 0), at(H, 0)
        n = z.shape[1]
        frame, var, total = at(frames, 0), frames.new_zeros(()), states.new_zeros(b)
        for k in range(1, min(K, t - 1) + 1):
            a = at(a_pad, k)
            h = self._cell(torch.cat([z, a], -1).reshape(b * n, -1), h.reshape(b * n, -1)).reshape(b, n, -1)
            z = self.transition(z, torch.cat([a, h], -1))[0]
            mean, std = self.decode_dist(torch.cat([z, h], -1) if self.decoder_memory else z, frame)
            std = std.detach()
            frame, var = frame + mean, var + std * std
            valid = at(m_pad.unsqueeze(-1), k).squeeze(-1)
            err = torch.linalg.vector_norm(at(o_pad, k) - frame, dim=-1)
            inv = (d / var.expand_as(frame).sum(-1)).sqrt()
            ll = -err * inv * d**0.5
            total = total + torch.where(valid, ll, ll.new_zeros(())).sum(1)
        return total * scale / K

    def predict(self, obs, actions, horizons=(1, 5, 10), generator=None):
        hs = check_horizons(horizons)
        obs, actions = self.obs_tensor(obs), self.action_tensor(actions)
        mean, _ = self.encode(obs, actions)
        a1h = self.embed_actions(actions)
        H = self._memory_seq(mean, a1h)
        b, t, s = mean.shape
        ahead = self.embed_actions(future_actions(actions, max(hs))).flatten(0, 1)
        z, h = mean.reshape(b * t, s), H.reshape(b * t, -1)
        current, out = obs.reshape(b * t, -1), {}
        for k in range(1, max(hs) + 1):
            a = ahead[:, k - 1]
            h = self._cell(torch.cat([z, a], -1), h)
            z = self.transition(z, torch.cat([a, h], -1))[0]
            current = current + self.decode(torch.cat([z, h], -1) if self.decoder_memory else z, current)
            if k in hs:
                out[k] = current.reshape(b, t, -1)
        return out


def run(knob: str, seed: int, memory: int, decoder_memory: bool) -> dict:
    """Train one `MemoryPOMDP` as the full run trains ours; its held-out errors and probe."""
    from ablation_quick import configure
    from haptic_click.reproduce.pipeline import knob_data
    from haptic_click.evaluate.prediction import prediction_error
    from haptic_click.evaluate.latent import clicked_probe

    torch.set_num_threads(1)
    cfg = configure({"ours_epochs": 4, "elbo.epochs": 10})
    train, val = knob_data(knob, cfg, seed)
    base = cfg.ours_model(train.obs_dim, train.n_actions, seed)
    model = MemoryPOMDP(memory_dim=memory, decoder_memory=decoder_memory, **base.config)
    t0 = time.process_time()
    hc.train_elbo(model, train, val, cfg.ours_elbo(seed, knob), progress=False)
    cpu = time.process_time() - t0
    with torch.no_grad():
        err = prediction_error(model, val)
    return {
        "knob": knob, "seed": seed, "memory": memory, "decoder_memory": decoder_memory, "elbo_cpu_s": round(cpu, 1),
        "prediction": {str(h): float(m) for h, (m, _) in err.items()},
        "probe": clicked_probe(model, train, val, seed=seed),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knob", default="speaker")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--memory", type=int, default=64, help="width of the GRU memory")
    ap.add_argument("--decoder-memory", action="store_true", help="the decoder reads the memory too")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "prototype_memory_prior.json"))
    args = ap.parse_args()
    from haptic_click.store.fileio import atomic_write_text

    runs = []
    for seed in args.seeds:
        runs.append(run(args.knob, seed, args.memory, args.decoder_memory))
        print(json.dumps(runs[-1]))
    out = Path(args.out)
    old = (
        json.loads(out.read_text())
        if out.exists()
        else {"script": "bench/prototype_memory_prior.py", "invocations": []}
    )
    old["invocations"].append({"args": vars(args), "runs": runs})
    atomic_write_text(out, json.dumps(old, indent=1))


if __name__ == "__main__":
    main()
