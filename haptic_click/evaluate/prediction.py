"""Multi-step prediction error of any ``Representation`` (the paper's Table I, left; §IV)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from ..data.batches import iterate_batches
from ..models import Representation
from ..models.base import batch_mask, check_horizons

__all__ = ["prediction_error", "prediction_errors"]


def prediction_errors(
    model: Representation, dataset: Any, horizons: Sequence[int] = (1, 5, 10), batch_size: int = 64, seed: int = 0
) -> dict[int, np.ndarray]:
    """Per-step L2 errors of the ``h``-step predictions of every held-out sequence.

    For every step ``t`` of every sequence with ``t + h`` inside its length,
    the model encodes ``o_<=t, a_<=t``, rolls forward with the recorded
    ``a_{t+1..t+h}`` and decodes the mean; the error is
    ``||o_hat_{t+h} - o_{t+h}||_2`` over the observation dims.

    Args:
        model: any `Representation`.
        dataset: a ``HapticDataset`` or a batch dict.
        horizons: steps ahead.
        batch_size: sequences per forward pass.
        seed: seed of a generator handed to ``predict`` (only the chance
            predictor draws from it).

    Returns:
        ``{h: errors}``, each a float64 array ``[n_pairs(h)]`` in dataset order.
    """
    hs = check_horizons(horizons)
    generator = torch.Generator().manual_seed(int(seed))
    errors: dict[int, list[np.ndarray]] = {h: [] for h in hs}
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            for batch in iterate_batches(dataset, batch_size, shuffle=False):
                obs, mask = batch["obs"].float(), batch_mask(batch)
                preds = model.predict(obs, batch["actions"], hs, generator=generator)
                t = obs.shape[1]
                for h in hs:
                    if h >= t:
                        continue
                    valid = mask[:, h:]  # t + h < length
                    err = torch.linalg.vector_norm(preds[h][:, : t - h] - obs[:, h:], dim=-1)
                    errors[h].append(err[valid].double().numpy())
    finally:
        model.train(was_training)
    return {h: np.concatenate(e) if e else np.zeros(0) for h, e in errors.items()}


def prediction_error(
    model: Representation, dataset: Any, horizons: Sequence[int] = (1, 5, 10), batch_size: int = 64, seed: int = 0
) -> dict[int, tuple[float, float]]:
    """Mean and std of the ``h``-step prediction error (Table I, left).

    Args:
        model: any `Representation`.
        dataset: held-out ``HapticDataset`` (or a batch dict).
        horizons: steps ahead.
        batch_size: sequences per forward pass.
        seed: seed for models that predict by sampling (chance).

    Returns:
        ``{h: (mean, std)}`` of the per-step L2 errors (population std);
        ``(nan, nan)`` for a horizon no sequence is long enough for.
    """
    out = {}
    for h, err in prediction_errors(model, dataset, horizons, batch_size, seed).items():
        out[h] = (float(err.mean()), float(err.std())) if err.size else (float("nan"), float("nan"))
    return out
