"""Helpers shared by the models: input conversion, one-hot and future actions, sizes, seeded initialisation."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F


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
        actions: ``[B, T]`` phases, or ``[B, T, A]`` continuous actions.
        horizon: how many steps ahead, ``H >= 0``.

    Returns:
        ``[B, T, H]`` (or ``[B, T, H, A]``) with ``out[b, t, k-1] = a_{t+k}``; beyond the
        last row the last recorded action is repeated (the plan only moves forward).
    """
    b, t, tail = actions.shape[0], actions.shape[1], tuple(actions.shape[2:])
    if horizon == 0:
        return actions.new_zeros((b, t, 0, *tail))
    pad = actions[:, -1:].expand(b, horizon, *tail)
    padded = torch.cat([actions, pad], dim=1)  # [B, T+H, ...]
    return padded.unfold(1, horizon, 1)[:, 1 : t + 1].movedim(-1, 2)  # windows starting at t+1


def action_config(continuous_actions: bool) -> dict[str, bool]:
    """The config entry of the action kind: named only when continuous.

    Checkpoints of models of phases (the simulator's) thus keep their config, and bytes,
    exactly as before continuous actions existed.
    """
    return {"continuous_actions": True} if continuous_actions else {}


def check_horizons(horizons: Sequence[int]) -> tuple[int, ...]:
    """Validate prediction horizons (non-negative ints) and return them as a tuple."""
    hs = tuple(int(h) for h in horizons)
    if not hs or min(hs) < 0:
        raise ValueError(f"horizons must be non-negative integers, got {tuple(horizons)!r}")
    return hs
