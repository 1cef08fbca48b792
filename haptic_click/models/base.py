"""The one interface shared by the deep POMDP and every baseline.

Evaluation and Q-learning take any `Representation`. Time convention
(the docs' "Time conventions" page): row ``t`` of an episode holds the action ``a_t``
executed during the step, then the observation ``o_t`` read after it (row 0: the reset
frame, ``a_0 = 0``).

* ``features(obs, actions)[:, t]`` summarises ``o_<=t, a_<=t`` (causal);
* ``step(feat_t, a_{t+1}) -> feat_{t+1}`` is the learned one-step model;
* ``predict(obs, actions, (h,))[h][:, t]`` is the mean prediction of
  ``o_{t+h}`` from the data up to ``t`` and the recorded ``a_{t+1..t+h}``;
  only entries with ``t + h < length`` have a target (the others use the
  last recorded action repeated and should be masked out);
* ``filter(B).step(o_t, a_t) -> feat_t`` is the online version of
  ``features`` (recurrent state carried, history never re-encoded).
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from ..data.batches import batch_mask  # noqa: F401  (re-exported: the models' former home)
from .tensors import (  # noqa: F401  (re-exported: their former home)
    action_config,
    as_actions,
    as_obs,
    check_horizons,
    check_sizes,
    future_actions,
    one_hot,
    seeded_init,
)

Batch = Mapping[str, torch.Tensor]


@dataclasses.dataclass(frozen=True)
class LossOptions:
    """Training-time switches of a loss; every default gives the plain objective."""

    kl_weight: float = 1.0
    """Multiplier of the KL terms (KL annealing sets it below 1 early on)."""
    free_nats: float = 0.0
    """Per-step KL below this many nats is not penalised (0 = off)."""
    overshoot_horizon: int = 0
    """Extra observation loss of the transition rolled k = 1..K steps ahead (0 = off)."""
    overshoot_weight: float = 1.0
    """Weight of the multi-step loss relative to the one-step terms."""
    reward_weight: float = 1.0
    """Multiplier of the reward log-likelihood (1 = the ELBO)."""


class OnlineFilter:
    """Online version of `features` for a batch of episodes.

    Call `step` once per control step with the observation just read and
    the action executed before it; it returns the same features that
    ``features()`` gives on the same history, without re-encoding it.
    """

    def __init__(self, batch_size: int):
        self.batch_size = int(batch_size)
        self.t = 0

    def reset(self) -> None:
        """Forget the history of every episode (start of new episodes)."""
        self.t = 0

    def step(self, obs: Any, prev_action: Any) -> torch.Tensor:
        """Advance the filter by one step.

        Args:
            obs: ``o_t``, ``[B, D]`` float.
            prev_action: ``a_t`` (executed before ``o_t``), ``[B]`` int (0 after reset).

        Returns:
            Features of ``o_<=t, a_<=t``, ``[B, F]``.
        """
        raise NotImplementedError


class Representation(nn.Module, abc.ABC):
    """Interface of a learned state representation of haptic sequences (abstract).

    Subclasses set ``obs_dim``, ``n_actions``, ``feature_dim`` and store their
    constructor arguments (JSON-serialisable) in ``self._config``, so that a
    checkpoint can rebuild them with ``cls(**model.config)``.
    """

    obs_dim: int
    n_actions: int
    """Phases (actions enter one-hot), or with ``continuous_actions`` the width ``A`` of the vectors."""
    feature_dim: int
    continuous_actions: bool = False
    """Actions are float vectors ``[..., A]`` embedded as they are (False: one-hot phases)."""
    _config: dict[str, Any]

    @property
    def config(self) -> dict[str, Any]:
        """Constructor arguments, enough to rebuild the model (a copy)."""
        return dict(self._config)

    def _field_error(self, field: str, msg: str) -> ValueError:
        return ValueError(f"{type(self).__name__}: field '{field}': {msg}")

    def obs_tensor(self, obs: Any) -> torch.Tensor:
        """Observations as float32 ``[..., D]``, refusing another width in one line."""
        x = as_obs(obs)
        if x.ndim == 0 or x.shape[-1] != self.obs_dim:
            raise self._field_error(
                "obs", f"expected {self.obs_dim} channels per frame (the model's obs_dim), got shape {list(x.shape)}"
            )
        return x

    def action_tensor(self, actions: Any) -> torch.Tensor:
        """Actions checked against the model: int64 phases ``[...]`` or float32 vectors ``[..., A]``.

        Raises:
            ValueError: one line naming the field: a phase outside ``[0, n_actions)``, float
                actions given to a model of phases, or vectors of another width.
        """
        n = self.n_actions
        if self.continuous_actions:
            x = actions if isinstance(actions, torch.Tensor) else torch.as_tensor(np.asarray(actions))
            if not x.is_floating_point() or x.ndim == 0 or x.shape[-1] != n:
                raise self._field_error(
                    "actions",
                    f"expected continuous actions, floats [..., {n}] (the model's "
                    f"n_actions), got {str(x.dtype).replace('torch.', '')} {list(x.shape)}",
                )
            return x.float()
        x = actions if isinstance(actions, torch.Tensor) else torch.as_tensor(np.asarray(actions))
        if x.is_floating_point() and not bool((x == x.round()).all()):
            raise self._field_error(
                "actions",
                f"continuous (non-integer) actions given to a model of {n} "
                "discrete phases; build it with continuous_actions=True",
            )
        x = x.long()
        if x.numel() and (int(x.min()) < 0 or int(x.max()) >= n):
            bad = int(x.max()) if int(x.max()) >= n else int(x.min())
            raise self._field_error("actions", f"phase {bad} outside [0, {n}) (the model's n_actions = {n})")
        return x

    def embed_actions(self, actions: Any) -> torch.Tensor:
        """What the networks read of an action, float ``[..., A]``: one-hot phases, or the vector itself."""
        a = self.action_tensor(actions)
        return a if self.continuous_actions else one_hot(a, self.n_actions)

    def check_data(self, data: Any, role: str = "data") -> None:
        """Refuse, in one line naming the source and field, data this model cannot read.

        Args:
            data: a ``HapticDataset`` (obs width, action kind and count are compared).
            role: what the data is for the message (``"train"``, ``"val"``).

        Raises:
            ValueError: another observation width, action kind, or number (or width) of actions.
        """
        if not hasattr(data, "obs_dim"):
            return  # a batch dict: checked tensor by tensor
        name, kind = type(self).__name__, "continuous" if self.continuous_actions else "discrete"
        where = f"{role} data {getattr(data, 'meta', {}).get('source', '')}".rstrip()
        if data.obs_dim != self.obs_dim:
            raise ValueError(
                f"{where}: field 'obs': {data.obs_dim} channels, but {name} was built for obs_dim={self.obs_dim}"
            )
        if data.action_kind != kind:
            raise ValueError(
                f"{where}: field 'actions': {data.action_kind} actions, but {name} was built for "
                f"{kind} ones (continuous_actions={self.continuous_actions})"
            )
        if data.n_actions != self.n_actions:
            what = "width" if self.continuous_actions else "number of phases"
            raise ValueError(
                f"{where}: field 'n_actions': {data.n_actions}, but {name} was built for "
                f"n_actions={self.n_actions} (the {what})"
            )

    @abc.abstractmethod
    def loss(
        self, batch: Batch, generator: torch.Generator | None = None, options: LossOptions | None = None
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """Training objective on a batch.

        Args:
            batch: dict with ``obs [B,T,D]``, ``actions [B,T]``, ``rewards [B,T]``,
                ``mask [B,T]`` (as ``HapticDataset.batches`` yields).
            generator: randomness of any sampling in the loss.
            options: training-time switches; ``None`` = plain objective.

        Returns:
            ``(loss, terms)``: scalar to minimise (per valid step) and the
            per-step value of each term as floats.
        """
        raise NotImplementedError

    @abc.abstractmethod
    def features(
        self, obs: Any, actions: Any, sample: bool = False, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Per-step state for Q-learning (causal).

        Args:
            obs: ``[B, T, D]``.
            actions: ``[B, T]``.
            sample: draw a sample instead of the mean (stochastic models only).
            generator: randomness for ``sample=True``.

        Returns:
            ``[B, T, F]``; row ``t`` summarises ``o_<=t, a_<=t``.
        """
        raise NotImplementedError

    def feature_sampler(self, obs: Any, actions: Any) -> Callable[[bool, torch.Generator | None], torch.Tensor]:
        """`features` of fixed sequences, to draw again and again (Q-learning resamples its states).

        Returns:
            ``draw(sample, generator) -> [B, T, F]``, equal to ``features(obs, actions, sample,
            generator)`` call for call; a model whose features are draws from a fixed posterior
            encodes the sequences once.
        """
        return lambda sample, generator: self.features(obs, actions, sample=sample, generator=generator)

    @abc.abstractmethod
    def step(
        self, feat: torch.Tensor, action: Any, sample: bool = False, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Learned one-step transition in feature space.

        Args:
            feat: ``feat_t``, ``[B, F]``.
            action: ``a_{t+1}``, ``[B]``.
            sample: sample the transition instead of its mean (stochastic models).
            generator: randomness for ``sample=True``.

        Returns:
            ``feat_{t+1}``, ``[B, F]``.
        """
        raise NotImplementedError

    @abc.abstractmethod
    def predict(
        self, obs: Any, actions: Any, horizons: Sequence[int] = (1, 5, 10), generator: torch.Generator | None = None
    ) -> dict[int, torch.Tensor]:
        """Mean prediction of ``o_{t+h}`` from ``o_<=t, a_<=t`` and ``a_{t+1..t+h}``.

        Args:
            obs: ``[B, T, D]``.
            actions: ``[B, T]``.
            horizons: steps ahead, each ``>= 0``.
            generator: randomness (only models that predict by sampling use it).

        Returns:
            ``{h: [B, T, D]}``; entry ``[:, t]`` predicts ``o_{t+h}``.
        """
        raise NotImplementedError

    @abc.abstractmethod
    def filter(self, batch_size: int) -> OnlineFilter:
        """Online filter for ``batch_size`` episodes run in lock step."""
        raise NotImplementedError
