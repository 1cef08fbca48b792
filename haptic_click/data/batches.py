"""Minibatches of any source: a `HapticDataset` or one batch dict (the data layer's torch side)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # torch loads on the first batch
    import torch

    from .dataset import HapticDataset


def batch_mask(batch: Mapping[str, Any]) -> "torch.Tensor":
    """Validity mask ``[B, T]`` of a batch: ``batch["mask"]``, else built from ``lengths``."""
    import torch

    if "mask" in batch:
        return batch["mask"].bool()
    t = batch["obs"].shape[1]
    return torch.arange(t)[None, :] < torch.as_tensor(batch["lengths"])[:, None]


def iterate_batches(
    data: Any, batch_size: int, shuffle: bool = False, seed: int | None = None
) -> Iterator[dict[str, torch.Tensor]]:
    """Minibatches of a ``HapticDataset`` or of one batch dict.

    Args:
        data: anything with ``.batches(batch_size, shuffle, seed)`` (a
            ``HapticDataset``), or a dict with ``obs [N,T,D]``, ``actions [N,T]``,
            ``rewards [N,T]`` and ``mask`` or ``lengths``.
        batch_size: sequences per batch.
        shuffle: permute the sequences (seeded).
        seed: seed of the permutation.

    Yields:
        Dicts with ``obs``, ``actions``, ``rewards``, ``mask``, ``lengths``,
        trimmed to the longest sequence of the batch.
    """
    import torch

    if not isinstance(data, Mapping):
        yield from data.batches(batch_size, shuffle=shuffle, seed=seed)
        return
    mask = batch_mask(data)
    n = mask.shape[0]
    if shuffle:
        order = torch.randperm(n, generator=torch.Generator().manual_seed(int(seed or 0)))
    else:
        order = torch.arange(n)
    for start in range(0, n, batch_size):
        idx = order[start : start + batch_size]
        m = mask[idx]
        t = max(int(m.sum(1).max()), 1)
        batch = {k: torch.as_tensor(data[k])[idx][:, :t] for k in ("obs", "actions", "rewards")}
        batch.update(mask=m[:, :t], lengths=m.sum(1))
        yield batch


def dataset_batch(ds: "HapticDataset", sel: np.ndarray) -> dict[str, torch.Tensor]:
    """Episodes ``sel`` of `ds` as fresh torch tensors trimmed to their longest length (`HapticDataset.to_batch`)."""
    import torch

    lengths = ds.lengths[sel]
    L = int(lengths.max())

    return {
        "obs": torch.from_numpy(ds.obs[sel, :L]),
        "actions": torch.from_numpy(ds.actions[sel, :L]),
        "rewards": torch.from_numpy(ds.rewards[sel, :L].astype(np.int64)),
        "mask": torch.from_numpy(np.arange(L) < lengths[:, None]),
        "lengths": torch.from_numpy(lengths),
    }
