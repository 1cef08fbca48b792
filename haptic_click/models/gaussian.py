"""Diagonal-Gaussian building blocks shared by every factor of the models.

The densities here are written out analytically (rather than through
``torch.distributions``) so that the ELBO is one batched expression; the
tests check each of them against ``torch.distributions``.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

#: Smallest standard deviation any head can output (a numerical guard, not a
#: modelling choice: the optional ``std_floor`` of the models is much larger).
MIN_STD = 1e-4

_LOG_2PI = math.log(2.0 * math.pi)


def mlp(in_dim: int, hidden_dim: int, out_dim: int) -> nn.Sequential:
    """Two-layer perceptron ``Linear -> tanh -> Linear -> tanh -> Linear``.

    "Two-layer" counts the hidden layers, as in the paper's description of
    each factor.

    Args:
        in_dim: input width.
        hidden_dim: width of both hidden layers.
        out_dim: output width.

    Returns:
        The module, mapping ``[..., in_dim]`` to ``[..., out_dim]``.
    """
    return nn.Sequential(
        nn.Linear(in_dim, hidden_dim),
        nn.Tanh(),
        nn.Linear(hidden_dim, hidden_dim),
        nn.Tanh(),
        nn.Linear(hidden_dim, out_dim),
    )


def positive_std(raw: torch.Tensor, floor: float = 0.0) -> torch.Tensor:
    """Map an unconstrained tensor to a standard deviation ``softplus(raw) + floor``.

    Args:
        raw: unconstrained values, any shape.
        floor: lower bound on the output; :data:`MIN_STD` is used when smaller.

    Returns:
        Positive tensor of the same shape.
    """
    return F.softplus(raw) + max(float(floor), MIN_STD)


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """Log-density of a diagonal Gaussian, summed over the last dimension.

    Args:
        x: values ``[..., K]``.
        mean: means ``[..., K]`` (broadcastable).
        std: standard deviations ``[..., K]`` (broadcastable, positive).

    Returns:
        ``log N(x; mean, diag(std^2))`` with shape ``[...]``.
    """
    z = (x - mean) / std
    return (-0.5 * (z * z + _LOG_2PI) - torch.log(std)).sum(-1)


def laplace_log_prob(x: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """Diagonal Laplace log-density summed over the last axis (its maximiser is the median).

    Args:
        x: ``[..., D]`` values.
        loc: ``[..., D]`` locations.
        scale: ``[..., D]`` scales ``b > 0`` (std ``sqrt(2) b``).

    Returns:
        ``[...]``.
    """
    return (-(x - loc).abs() / scale - torch.log(2.0 * scale)).sum(-1)


def gaussian_kl(mean_q: torch.Tensor, std_q: torch.Tensor, mean_p: torch.Tensor, std_p: torch.Tensor) -> torch.Tensor:
    """Analytic ``KL(N(mean_q, std_q^2) || N(mean_p, std_p^2))`` summed over the last dim.

    Args:
        mean_q: ``[..., K]``.
        std_q: ``[..., K]``, positive.
        mean_p: ``[..., K]`` (broadcastable).
        std_p: ``[..., K]`` (broadcastable), positive.

    Returns:
        KL divergence per leading index, ``[...]``.
    """
    var_ratio = (std_q / std_p) ** 2
    mahal = ((mean_q - mean_p) / std_p) ** 2
    return 0.5 * (var_ratio + mahal - 1.0 - torch.log(var_ratio)).sum(-1)


def kl_to_standard_normal(mean: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """Analytic ``KL(N(mean, std^2) || N(0, I))`` summed over the last dim.

    Args:
        mean: ``[..., K]``.
        std: ``[..., K]``, positive.

    Returns:
        ``[...]``.
    """
    var = std * std
    return 0.5 * (var + mean * mean - 1.0 - torch.log(var)).sum(-1)


def standard_normal(shape: tuple[int, ...], generator: torch.Generator | None, like: torch.Tensor) -> torch.Tensor:
    """Draw ``N(0, 1)`` noise from an explicit generator.

    For ``[batch, time, K]`` shapes the noise is drawn one step at a time, so
    that appending padding steps at the end of the time axis never changes the
    noise of the earlier steps (padding then leaves a sampled ELBO unchanged).

    Args:
        shape: output shape; when 3-D it is read as ``[batch, time, K]``.
        generator: source of randomness; ``None`` uses torch's default one
            (only acceptable in interactive use).
        like: tensor whose dtype and device the noise takes.

    Returns:
        Noise of the requested shape.
    """
    if len(shape) == 3:  # one draw per step: torch's vectorised sampler mixes blocks of 16
        b, t, k = shape
        steps = [torch.randn((b, k), generator=generator, dtype=like.dtype) for _ in range(t)]
        return torch.stack(steps, dim=1).to(like.device) if steps else like.new_zeros(shape)
    return torch.randn(shape, generator=generator, dtype=like.dtype, device=like.device)
