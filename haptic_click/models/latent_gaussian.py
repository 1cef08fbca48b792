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

from .base import (
    Representation,
    check_horizons,
    future_actions,
)
from .gaussian import standard_normal


def _sample_or_mean(mean: torch.Tensor, std: torch.Tensor, sample: bool, generator) -> torch.Tensor:
    return mean + std * standard_normal(tuple(mean.shape), generator, mean) if sample else mean


class LatentGaussianModel(Representation):
    """A `Representation` whose state ``s_t`` is a diagonal Gaussian (its mean is the feature).

    Subclasses provide ``encode(obs, actions) -> (mean, std)`` ``[B, T, S]``, the modules
    ``transition`` (``(s, a_onehot) -> (mean, std)``) and ``observation`` (``s -> (mean, std)``),
    and ``observation_mode``: ``"absolute"`` (the decoder gives the frame) or ``"delta"``
    (it gives the change from the previous frame).
    """

    observation_mode: str = "absolute"
    transition: torch.nn.Module
    observation: torch.nn.Module

    @abc.abstractmethod
    def encode(self, obs: Any, actions: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """``q(s_t | ...)`` of every step: ``(mean, std)``, each ``[B, T, S]``."""
        raise NotImplementedError

    def features(self, obs, actions, sample=False, generator=None):
        """The state's mean (or a reparameterised sample) at every step, ``[B, T, S]``."""
        mean, std = self.encode(obs, actions)
        return _sample_or_mean(mean, std, sample, generator)

    def step(self, feat, action, sample=False, generator=None):
        """``s_{t+1}`` from ``p(s_{t+1} | s_t, a_{t+1})``: its mean, or a sample."""
        mean, std = self.transition(feat, self.embed_actions(action))
        return _sample_or_mean(mean, std, sample, generator)

    def decode(self, state: torch.Tensor) -> torch.Tensor:
        """Decoder mean, ``[..., S] -> [..., D]``: the frame, or (``"delta"``) its change."""
        return self.observation(state)[0]

    def predict(self, obs, actions, horizons=(1, 5, 10), generator=None):
        """Roll the transition mean from every encoded ``s_t`` with the recorded actions and decode.

        All ``B * T`` starting states are rolled together. In ``"delta"`` mode the
        prediction is ``o_t`` plus the decoded changes along the way.

        Returns:
            ``{h: [B, T, D]}``, entry ``[:, t]`` predicting ``o_{t+h}``.
        """
        hs = check_horizons(horizons)
        obs, actions = self.obs_tensor(obs), self.action_tensor(actions)
        mean, _ = self.encode(obs, actions)
        b, t, s = mean.shape
        ahead = future_actions(actions, max(hs)).flatten(0, 1)  # [B*T, H] (or [B*T, H, A])
        z = mean.reshape(b * t, s)
        delta = self.observation_mode == "delta"
        frame = obs.reshape(b * t, -1) if delta else self.decode(z)
        out = {}
        for k in range(max(hs) + 1):
            if k > 0:
                z = self.step(z, ahead[:, k - 1])
                frame = frame + self.decode(z) if delta else self.decode(z)
            if k in hs:
                out[k] = frame.reshape(b, t, -1)
        return {h: out[h] for h in hs}
