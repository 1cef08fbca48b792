"""`LatentGaussianModel`: the shared half of the deep POMDP and the non-recurrent baseline.

Both encode a sequence into a diagonal Gaussian state per step, move it with
a learned transition ``p(s_{t+1} | s_t, a_{t+1})`` and decode it with an
observation model. Given ``encode``, ``transition`` and ``observation``, this
base gives ``features``, ``step``, ``decode`` and ``predict`` once, for both.
"""

from __future__ import annotations

import abc
from typing import Any

import torch

from .base import Representation, check_horizons, future_actions
from .gaussian import standard_normal


def sample_or_mean(mean: torch.Tensor, std: torch.Tensor, sample: bool, generator) -> torch.Tensor:
    """A reparameterised sample of ``N(mean, std^2)`` (``sample``), else `mean`."""
    return mean + std * standard_normal(tuple(mean.shape), generator, mean) if sample else mean


class LatentGaussianModel(Representation):
    """A `Representation` whose state ``s_t`` is a diagonal Gaussian (its mean is the feature).

    Subclasses provide ``encode(obs, actions) -> (mean, std)`` ``[B, T, S]``, the modules
    ``transition`` (``(s, a_onehot) -> (mean, std)``) and ``observation`` (``s -> (mean, std)``),
    and ``observation_mode``: ``"absolute"`` (the decoder gives the frame) or ``"delta"``
    (it gives the change from the previous frame). With ``decoder_reads_frame`` the
    observation model also reads the previous frame ``o_{t-1}`` (``observation(s, o_prev)``);
    rollouts then hand it their own previous prediction.
    """

    observation_mode: str = "absolute"
    decoder_reads_frame: bool = False
    transition: torch.nn.Module
    observation: torch.nn.Module

    @abc.abstractmethod
    def encode(self, obs: Any, actions: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """``q(s_t | ...)`` of every step: ``(mean, std)``, each ``[B, T, S]``."""
        raise NotImplementedError

    def features(self, obs, actions, sample=False, generator=None):
        """The state's mean (or a reparameterised sample) at every step, ``[B, T, S]``."""
        mean, std = self.encode(obs, actions)
        return sample_or_mean(mean, std, sample, generator)

    def feature_sampler(self, obs, actions):
        """Encodes once; every call draws from the same posterior (as `features` would)."""
        mean, std = self.encode(obs, actions)
        return lambda sample, generator: sample_or_mean(mean, std, sample, generator)

    def step(self, feat, action, sample=False, generator=None):
        """``s_{t+1}`` from ``p(s_{t+1} | s_t, a_{t+1})``: its mean, or a sample."""
        mean, std = self.transition(feat, self.embed_actions(action))
        return sample_or_mean(mean, std, sample, generator)

    def decode(self, state: torch.Tensor, prev_frame: torch.Tensor | None = None) -> torch.Tensor:
        """Decoder mean, ``[..., S] -> [..., D]``: the frame, or (``"delta"``) its change.

        Args:
            state: ``[..., S]``.
            prev_frame: ``[..., D]`` the frame one step earlier (read only, and then
                required, with ``decoder_reads_frame``).
        """
        return self.observation(state, prev_frame if self.decoder_reads_frame else None)[0]

    def predict(self, obs, actions, horizons=(1, 5, 10), generator=None):
        """Roll the transition mean from every encoded ``s_t`` with the recorded actions and decode.

        All ``B * T`` starting states are rolled together. In ``"delta"`` mode the
        prediction is ``o_t`` plus the decoded changes along the way.

        Returns:
            ``{h: [B, T, D]}``, entry ``[:, t]`` predicting ``o_{t+h}``.
        """
        hs = check_horizons(horizons)
        obs, actions = self.obs_tensor(obs), self.action_tensor(actions)
        mean = self.features(obs, actions)  # the posterior mean (and whatever else `step` carries)
        b, t, s = mean.shape
        ahead = future_actions(actions, max(hs)).flatten(0, 1)  # [B*T, H] (or [B*T, H, A])
        z = mean.reshape(b * t, s)
        delta = self.observation_mode == "delta"
        current = obs.reshape(b * t, -1)  # o_t, then each step's prediction (what the decoder reads)
        if delta:
            frame = current
        else:
            before = torch.cat([torch.zeros_like(obs[:, :1]), obs[:, :-1]], 1).reshape(b * t, -1)
            frame = self.decode(z, before)
        out = {}
        for k in range(max(hs) + 1):
            if k > 0:
                z = self.step(z, ahead[:, k - 1])
                change_or_frame = self.decode(z, current)
                frame = current + change_or_frame if delta else change_or_frame
                current = frame
            if k in hs:
                out[k] = frame.reshape(b, t, -1)
        return {h: out[h] for h in hs}
