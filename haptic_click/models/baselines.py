"""The paper's learned baselines (§IV-B), behind the same `Representation`.

* `NonRecurrent`: ``q(z_t | o_{t-4..t}, a_{t-4..t})`` from a sliding
  window of 5 frames (Embed-to-Control style), with a one-step latent
  transition and a decoder;
* `LSTMPredictor`: ``o_{t+1} ~ g(h_t, a_{t+1})`` with ``h_t`` an LSTM
  over ``(o_t, a_t)`` (DeepMPC style);
* `ChancePredictor` (in `chance`) predicts a random training frame.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from .base import (
    OnlineFilter,
    Representation,
    action_config,
    batch_mask,
    check_horizons,
    check_sizes,
    future_actions,
    seeded_init,
)
from .gaussian import gaussian_kl, kl_to_standard_normal, mlp, positive_std, standard_normal
from .generative import ObservationModel, TransitionModel
from .latent_gaussian import LatentGaussianModel


def _window(x: torch.Tensor, window: int) -> torch.Tensor:
    """Stack the last ``window`` rows of every step, zero-padded at the start.

    Args:
        x: ``[B, T, K]``.
        window: ``W``.

    Returns:
        ``[B, T, W * K]``, oldest row first.
    """
    b, t, k = x.shape
    padded = torch.cat([x.new_zeros(b, window - 1, k), x], dim=1)
    return padded.unfold(1, window, 1).transpose(2, 3).reshape(b, t, window * k)


class NonRecurrent(LatentGaussianModel):
    """``q(z_t | o_{t-W+1..t}, a_{t-W+1..t})``: Embed-to-Control-style window encoder.

    A Gaussian encoder over the last ``window`` frames and actions (zeros
    before the start), a transition ``p(z_{t+1} | z_t, a_{t+1})`` and a decoder
    ``p(o_t | z_t)``. The loss (E2C) is the reconstruction and one-step
    prediction log-likelihoods, the KL of ``q(z_t)`` to ``N(0, I)`` and the
    KL of ``q(z_{t+1})`` to the transition from a sample of ``q(z_t)``.

    Args:
        obs_dim: ``D``.
        n_actions: ``A``.
        latent_dim: ``S`` (also the feature size).
        hidden_dim: width of every MLP.
        window: frames seen by the encoder (5 in the paper).
        std_floor: floor on every std (0 = off).
        seed: seed of the parameter initialisation.
        continuous_actions: actions are float vectors of width ``n_actions``, read as they
            are (False: ``n_actions`` phases, one-hot).
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        latent_dim: int = 16,
        hidden_dim: int = 128,
        window: int = 5,
        std_floor: float = 0.0,
        seed: int = 0,
        continuous_actions: bool = False,
    ):
        super().__init__()
        check_sizes(
            "NonRecurrent",
            obs_dim=obs_dim,
            n_actions=n_actions,
            latent_dim=latent_dim,
            hidden_dim=hidden_dim,
            window=window,
        )
        self._config = dict(
            obs_dim=int(obs_dim), n_actions=int(n_actions), latent_dim=int(latent_dim),
            hidden_dim=int(hidden_dim), window=int(window), std_floor=float(std_floor),
            seed=int(seed), **action_config(continuous_actions),
        )  # fmt: skip
        self.continuous_actions = bool(continuous_actions)
        self.obs_dim, self.n_actions, self.window = int(obs_dim), int(n_actions), int(window)
        self.latent_dim = self.feature_dim = int(latent_dim)
        self.std_floor = float(std_floor)
        with seeded_init(seed):
            self.encoder = mlp(window * (obs_dim + n_actions), hidden_dim, 2 * latent_dim)
            self.transition = TransitionModel(latent_dim, n_actions, hidden_dim, std_floor)
            self.observation = ObservationModel(latent_dim, obs_dim, hidden_dim, std_floor)

    def _encode_frames(self, frames: torch.Tensor):
        """``[..., W*(D+A)]`` window -> ``(mean, std)`` ``[..., S]``."""
        mean, raw = self.encoder(frames).split(self.latent_dim, dim=-1)
        return mean, positive_std(raw, self.std_floor)

    def encode(self, obs: Any, actions: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """``q(z_t | window)`` of every step: ``(mean, std)``, each ``[B, T, S]``."""
        x = torch.cat([self.obs_tensor(obs), self.embed_actions(actions)], dim=-1)
        return self._encode_frames(_window(x, self.window))

    def loss(self, batch, generator=None, options=None):
        """E2C loss per valid step; uses ``options.kl_weight`` only."""
        kl_weight = 1.0 if options is None else options.kl_weight
        obs, actions, mask = self.obs_tensor(batch["obs"]), self.action_tensor(batch["actions"]), batch_mask(batch)
        mean, std = self.encode(obs, actions)
        z = mean + std * standard_normal(tuple(mean.shape), generator, mean)
        zero = mean.new_zeros(())
        pair = mask[:, 1:]
        recon = torch.where(mask, self.observation.log_prob(obs, z), zero).sum()
        t_mean, t_std = self.transition(z[:, :-1], self.embed_actions(actions[:, 1:]))
        pred = torch.where(pair, self.observation.log_prob(obs[:, 1:], t_mean), zero).sum()
        kl_prior = torch.where(mask, kl_to_standard_normal(mean, std), zero).sum()
        kl_next = gaussian_kl(mean[:, 1:], std[:, 1:], t_mean, t_std)
        kl_next = torch.where(pair, kl_next, zero).sum()
        n = mask.sum().clamp(min=1)
        loss = -(recon + pred - kl_weight * (kl_prior + kl_next)) / n
        terms = {"recon_loglik": recon, "pred_loglik": pred, "kl_prior": kl_prior, "kl_next": kl_next}
        return loss, {k: float(v.detach() / n) for k, v in terms.items()}

    def filter(self, batch_size: int) -> OnlineFilter:
        """Online encoder over a rolling window buffer."""
        return _WindowFilter(self, batch_size)


class _WindowFilter(OnlineFilter):
    """Keeps the last ``W`` frames (zeros at the start) and encodes them."""

    def __init__(self, model: NonRecurrent, batch_size: int):
        super().__init__(batch_size)
        self.model = model
        self.reset()

    def reset(self) -> None:
        super().reset()
        width = self.model.obs_dim + self.model.n_actions
        self.buffer = torch.zeros(self.batch_size, self.model.window, width)

    @torch.no_grad()
    def step(self, obs, prev_action):
        row = torch.cat(
            [
                self.model.obs_tensor(obs).reshape(self.batch_size, -1),
                self.model.embed_actions(prev_action).reshape(self.batch_size, -1),
            ],
            dim=-1,
        )
        self.buffer = torch.cat([self.buffer[:, 1:], row[:, None]], dim=1)
        self.t += 1
        return self.model._encode_frames(self.buffer.reshape(self.batch_size, -1))[0]


class LSTMPredictor(Representation):
    """``o_{t+1} ~ g(h_t, a_{t+1})`` with ``(h_t, c_t) = LSTM((o_t, a_t), (h_{t-1}, c_{t-1}))``.

    The DeepMPC-style recurrent baseline, trained on the squared error of the
    one-step prediction. Its features are the full LSTM state ``[h_t, c_t]``
    (``F = 2 * hidden_dim``): ``h_t`` alone would not let `step`
    advance the recurrence, and Q-learning's exploration needs that. Multi-step
    prediction feeds its own predictions back as the next observation.

    Args:
        obs_dim: ``D``.
        n_actions: ``A``.
        hidden_dim: LSTM size ``H``.
        head_hidden_dim: width of the prediction MLP (default ``hidden_dim``).
        seed: seed of the parameter initialisation.
        continuous_actions: actions are float vectors of width ``n_actions``, read as they
            are (False: ``n_actions`` phases, one-hot).
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden_dim: int = 64,
        head_hidden_dim: int | None = None,
        seed: int = 0,
        continuous_actions: bool = False,
    ):
        super().__init__()
        check_sizes(
            "LSTMPredictor",
            obs_dim=obs_dim,
            n_actions=n_actions,
            hidden_dim=hidden_dim,
            head_hidden_dim=head_hidden_dim,
        )
        head_hidden_dim = int(head_hidden_dim or hidden_dim)
        self._config = dict(
            obs_dim=int(obs_dim), n_actions=int(n_actions), hidden_dim=int(hidden_dim),
            head_hidden_dim=head_hidden_dim, seed=int(seed), **action_config(continuous_actions),
        )  # fmt: skip
        self.continuous_actions = bool(continuous_actions)
        self.obs_dim, self.n_actions, self.hidden_dim = int(obs_dim), int(n_actions), int(hidden_dim)
        self.feature_dim = 2 * self.hidden_dim
        with seeded_init(seed):
            self.lstm = nn.LSTM(obs_dim + n_actions, hidden_dim, batch_first=True)
            self.head = mlp(hidden_dim + n_actions, head_hidden_dim, obs_dim)

    def _inputs(self, obs, actions) -> torch.Tensor:
        return torch.cat([self.obs_tensor(obs), self.embed_actions(actions)], dim=-1)

    def _predict_next(self, h: torch.Tensor, action_onehot: torch.Tensor) -> torch.Tensor:
        """``o_{t+1}`` mean from ``h_t`` and ``a_{t+1}`` one-hot."""
        return self.head(torch.cat([h, action_onehot], dim=-1))

    def loss(self, batch, generator=None, options=None):
        """Squared error of ``o_{t+1}`` summed over dims, per valid pair; ignores options."""
        obs, actions, mask = self.obs_tensor(batch["obs"]), self.action_tensor(batch["actions"]), batch_mask(batch)
        h, _ = self.lstm(self._inputs(obs, actions))
        pred = self._predict_next(h[:, :-1], self.embed_actions(actions[:, 1:]))
        sse = ((pred - obs[:, 1:]) ** 2).sum(-1)
        pair = mask[:, 1:]
        n = pair.sum().clamp(min=1)
        loss = torch.where(pair, sse, sse.new_zeros(())).sum() / n
        return loss, {"pred_sse": float(loss.detach())}

    def features(self, obs, actions, sample=False, generator=None):
        """``[h_t, c_t]`` of every step, ``[B, T, 2H]`` (deterministic; ``sample`` ignored)."""
        x = self._inputs(obs, actions)
        state, feats = None, []
        for t in range(x.shape[1]):
            _, state = self.lstm(x[:, t : t + 1], state)
            feats.append(torch.cat([state[0][0], state[1][0]], dim=-1))
        return torch.stack(feats, dim=1)

    def feature_sampler(self, obs, actions):
        """The features are deterministic: computed once, the same at every call."""
        feats = self.features(obs, actions)
        return lambda sample, generator: feats

    def step(self, feat, action, sample=False, generator=None):
        """Predict ``o_{t+1}`` from ``h_t, a_{t+1}``, feed it back, return ``[h_{t+1}, c_{t+1}]``."""
        return self._advance(feat, self.embed_actions(action))[0]

    def _advance(self, feat: torch.Tensor, action_onehot: torch.Tensor):
        h, c = feat.split(self.hidden_dim, dim=-1)
        o_next = self._predict_next(h, action_onehot)
        x = torch.cat([o_next, action_onehot], dim=-1)[:, None]
        _, (h2, c2) = self.lstm(x, (h[None].contiguous(), c[None].contiguous()))
        return torch.cat([h2[0], c2[0]], dim=-1), o_next

    def predict(self, obs, actions, horizons=(1, 5, 10), generator=None):
        """Multi-step prediction feeding its own outputs back (``B*T`` starts at once).

        Horizon 0 returns the observed ``o_t`` (the LSTM reads it as input).
        """
        hs = check_horizons(horizons)
        obs, actions = self.obs_tensor(obs), self.action_tensor(actions)
        if max(hs) == 0:
            return {0: obs}
        feats = self.features(obs, actions)
        b, t, f = feats.shape
        ahead = self.embed_actions(future_actions(actions, max(hs))).flatten(0, 1)  # [B*T, H, A]
        feat, out = feats.reshape(b * t, f), {0: obs}
        for k in range(1, max(hs) + 1):
            feat, o_next = self._advance(feat, ahead[:, k - 1])
            if k in hs:
                out[k] = o_next.reshape(b, t, -1)
        return {h: out[h] for h in hs}

    def filter(self, batch_size: int) -> OnlineFilter:
        """Online LSTM over ``(o_t, a_t)``; returns ``[h_t, c_t]``."""
        return _LSTMFilter(self, batch_size)


class _LSTMFilter(OnlineFilter):
    """Carries ``(h, c)`` of `LSTMPredictor`."""

    def __init__(self, model: LSTMPredictor, batch_size: int):
        super().__init__(batch_size)
        self.model = model
        self.state = None

    def reset(self) -> None:
        super().reset()
        self.state = None

    @torch.no_grad()
    def step(self, obs, prev_action):
        a = self.model.action_tensor(prev_action)
        x = self.model._inputs(
            self.model.obs_tensor(obs).reshape(self.batch_size, 1, -1),
            a.reshape(self.batch_size, 1, -1) if self.model.continuous_actions else a.reshape(self.batch_size, 1),
        )
        _, self.state = self.model.lstm(x, self.state)
        self.t += 1
        return torch.cat([self.state[0][0], self.state[1][0]], dim=-1)
