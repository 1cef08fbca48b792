"""The one interface shared by the deep POMDP and every baseline.

Evaluation and Q-learning take any `Representation`. Time convention
(the package's time convention): row ``t`` of an episode holds the action ``a_t`` executed
during the step, then the observation ``o_t`` read after it (row 0: the reset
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
import contextlib
import dataclasses
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ..data import batch_mask  # noqa: F401  (re-exported: the models' former home)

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


def check_sizes(owner: str, **sizes: Any) -> None:
    """Refuse, in one line naming the argument, a size that is not a positive integer.

    Args:
        owner: the class name for the message.
        **sizes: argument name -> value (``None`` values are skipped).

    Raises:
        ValueError: a value that is not an integer >= 1 (a bool or a float is not one).
    """
    for name, value in sizes.items():
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{owner}: {name} must be a positive integer, got {value!r}")


@contextlib.contextmanager
def seeded_init(seed: int) -> Iterator[None]:
    """Scope torch's global generator to ``seed`` while parameters are created.

    ``nn.Linear`` and ``nn.LSTM`` initialise from the global generator; this
    forks it, so constructing a model is reproducible for a seed and leaves
    the caller's random state untouched.

    Args:
        seed: the initialisation seed.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        yield


def as_obs(obs: Any) -> torch.Tensor:
    """Convert observations (tensor or array) to a float32 tensor ``[..., D]``."""
    if isinstance(obs, torch.Tensor):
        return obs.float()
    return torch.as_tensor(np.asarray(obs), dtype=torch.float32)


def as_actions(actions: Any) -> torch.Tensor:
    """Convert actions (tensor or array) to an int64 tensor ``[...]``."""
    if isinstance(actions, torch.Tensor):
        return actions.long()
    return torch.as_tensor(np.asarray(actions), dtype=torch.int64)


def one_hot(actions: torch.Tensor, n_actions: int) -> torch.Tensor:
    """One-hot float encoding ``[...]`` -> ``[..., n_actions]``."""
    return F.one_hot(actions.long(), n_actions).float()


def future_actions(actions: torch.Tensor, horizon: int) -> torch.Tensor:
    """Recorded actions ahead of every step, for vectorised multi-step prediction.

    Args:
        actions: ``[B, T]`` int64.
        horizon: how many steps ahead, ``H >= 0``.

    Returns:
        ``[B, T, H]`` with ``out[b, t, k-1] = a_{t+k}``; beyond the last row
        the last recorded action is repeated (the plan only moves forward).
    """
    b, t = actions.shape
    if horizon == 0:
        return actions.new_zeros((b, t, 0))
    pad = actions[:, -1:].expand(b, horizon)
    padded = torch.cat([actions, pad], dim=1)  # [B, T+H]
    return padded.unfold(1, horizon, 1)[:, 1 : t + 1]  # windows starting at t+1


def check_horizons(horizons: Sequence[int]) -> tuple[int, ...]:
    """Validate prediction horizons (non-negative ints) and return them as a tuple."""
    hs = tuple(int(h) for h in horizons)
    if not hs or min(hs) < 0:
        raise ValueError(f"horizons must be non-negative integers, got {tuple(horizons)!r}")
    return hs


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
    feature_dim: int
    _config: dict[str, Any]

    @property
    def config(self) -> dict[str, Any]:
        """Constructor arguments, enough to rebuild the model (a copy)."""
        return dict(self._config)

    @abc.abstractmethod
    def loss(
        self,
        batch: Batch,
        generator: torch.Generator | None = None,
        options: LossOptions | None = None,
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
        self,
        obs: Any,
        actions: Any,
        sample: bool = False,
        generator: torch.Generator | None = None,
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

    @abc.abstractmethod
    def step(
        self,
        feat: torch.Tensor,
        action: Any,
        sample: bool = False,
        generator: torch.Generator | None = None,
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
        self,
        obs: Any,
        actions: Any,
        horizons: Sequence[int] = (1, 5, 10),
        generator: torch.Generator | None = None,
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
