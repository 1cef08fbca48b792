"""The chance predictor of Table I: ``o_{t+h}`` predicted by a random training frame."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from .base import OnlineFilter, Representation, action_config, as_obs, batch_mask, check_horizons, check_sizes


class ChancePredictor(Representation):
    """``p(o_{t+h}) = Uniform(training frames)``: predicts a frame drawn at random.

    It has no parameters and no state: `fit` stores every valid frame
    of the training set, and `predict` draws from them (seeded). Its
    features are empty (``F = 0``); Q-learning has no use for it (the chance
    *controller* is ``sim.ChanceController``). ``train_elbo`` calls `fit`.

    Args:
        obs_dim: ``D``.
        n_actions: ``A`` (kept for the interface).
        n_frames: size of the frame bank (set by `fit`; given when a
            checkpoint rebuilds the model).
        seed: seed of the draws when ``predict`` gets no generator.
        continuous_actions: the actions it is given are vectors of width ``n_actions``.
    """

    def __init__(
        self, obs_dim: int, n_actions: int = 3, n_frames: int = 0, seed: int = 0, continuous_actions: bool = False
    ):
        super().__init__()
        check_sizes("ChancePredictor", obs_dim=obs_dim, n_actions=n_actions)
        if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 0:
            raise ValueError(f"ChancePredictor: n_frames must be a non-negative integer, got {n_frames!r}")
        self.obs_dim, self.n_actions, self.feature_dim = int(obs_dim), int(n_actions), 0
        self.seed, self.continuous_actions = int(seed), bool(continuous_actions)
        self.register_buffer("frames", torch.zeros(int(n_frames), self.obs_dim))

    @property
    def config(self) -> dict[str, Any]:
        """Constructor arguments (``n_frames`` follows the fitted bank)."""
        return dict(
            obs_dim=self.obs_dim, n_actions=self.n_actions,
            n_frames=int(self.frames.shape[0]), seed=self.seed, **action_config(self.continuous_actions),
        )  # fmt: skip

    def fit(self, data: Any) -> ChancePredictor:
        """Store every valid frame of a dataset (or of a batch dict).

        Args:
            data: a ``HapticDataset`` (``.obs``, ``.mask``) or a dict with
                ``obs [N,T,D]`` and ``mask`` or ``lengths``.

        Returns:
            ``self``.
        """
        if isinstance(data, Mapping):
            obs, mask = as_obs(data["obs"]), batch_mask(data)
        else:
            obs, mask = as_obs(data.obs), torch.as_tensor(np.asarray(data.mask))
        frames = obs[mask.bool()]
        if frames.shape[0] == 0:
            raise ValueError("ChancePredictor.fit: the dataset has no valid frame")
        self.frames = frames.clone()
        return self

    def loss(self, batch, generator=None, options=None):
        """Not trainable: use `fit`."""
        raise NotImplementedError("ChancePredictor has nothing to train; call fit(dataset)")

    def features(self, obs, actions, sample=False, generator=None):
        """Empty features ``[B, T, 0]``."""
        obs = self.obs_tensor(obs)
        return obs.new_zeros(obs.shape[0], obs.shape[1], 0)

    def step(self, feat, action, sample=False, generator=None):
        """Identity on the empty features."""
        return feat

    def predict(self, obs, actions, horizons=(1, 5, 10), generator=None):
        """A random training frame for every step and horizon.

        Args:
            obs: ``[B, T, D]`` (only its shape is used).
            actions: ignored.
            horizons: steps ahead.
            generator: source of the draws; ``None`` = a fresh one seeded with
                ``seed`` (so repeated calls repeat the draws).

        Returns:
            ``{h: [B, T, D]}``.
        """
        hs = check_horizons(horizons)
        if self.frames.shape[0] == 0:
            raise RuntimeError("ChancePredictor.predict before fit(dataset)")
        obs = as_obs(obs)
        if generator is None:
            generator = torch.Generator().manual_seed(self.seed)
        b, t = obs.shape[:2]
        out = {}
        for h in hs:
            idx = torch.randint(self.frames.shape[0], (b, t), generator=generator)
            out[h] = self.frames[idx]
        return out

    def filter(self, batch_size: int) -> OnlineFilter:
        """Filter returning empty features ``[B, 0]``."""
        return _EmptyFilter(batch_size)


class _EmptyFilter(OnlineFilter):
    def step(self, obs, prev_action):
        self.t += 1
        return torch.zeros(self.batch_size, 0)


class LastFramePredictor(Representation):
    """Persistence: ``o_hat_{t+h} = o_t`` for every horizon (the forecast to beat).

    No parameters. Its features are the current frame itself (``F = D``),
    so the raw frame can stand beside the learned states wherever a
    representation is asked for (a probe, a Q-network).

    Args:
        obs_dim: ``D``.
        n_actions: ``A`` (kept for the interface).
        continuous_actions: the actions it is given are vectors of width ``n_actions``.
    """

    def __init__(self, obs_dim: int, n_actions: int = 3, continuous_actions: bool = False):
        super().__init__()
        check_sizes("LastFramePredictor", obs_dim=obs_dim, n_actions=n_actions)
        self.obs_dim, self.n_actions, self.feature_dim = int(obs_dim), int(n_actions), int(obs_dim)
        self.continuous_actions = bool(continuous_actions)

    @property
    def config(self) -> dict[str, Any]:
        """Constructor arguments."""
        return dict(obs_dim=self.obs_dim, n_actions=self.n_actions, **action_config(self.continuous_actions))

    def fit(self, data: Any) -> LastFramePredictor:
        """Nothing to learn; returns ``self`` (``train_elbo`` calls it)."""
        return self

    def loss(self, batch, generator=None, options=None):
        """Not trainable."""
        raise NotImplementedError("LastFramePredictor has nothing to train")

    def features(self, obs, actions, sample=False, generator=None):
        """The frames themselves, ``[B, T, D]``."""
        return self.obs_tensor(obs)

    def step(self, feat, action, sample=False, generator=None):
        """Persistence: the next frame is the current one."""
        return feat

    def predict(self, obs, actions, horizons=(1, 5, 10), generator=None):
        """``{h: o_t}`` for every step and horizon, ``[B, T, D]`` each."""
        obs = self.obs_tensor(obs)
        return {h: obs for h in check_horizons(horizons)}

    def filter(self, batch_size: int) -> OnlineFilter:
        """Filter returning the current frame ``[B, D]``."""
        return _FrameFilter(batch_size)


class _FrameFilter(OnlineFilter):
    def step(self, obs, prev_action):
        self.t += 1
        return torch.as_tensor(obs, dtype=torch.float32)
