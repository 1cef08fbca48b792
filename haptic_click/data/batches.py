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


def length_grouped(order: np.ndarray, lengths: np.ndarray, batch_size: int, groups: int, seed: int | None) -> list:
    """The batches of a shuffled `order`, with the sequences of every `groups` batches sorted by length.

    Each run of ``groups * batch_size`` sequences of `order` is sorted by length (stably) and cut
    into `groups` batches; the batches are then put in an order drawn from `seed` (so a batch of
    short sequences is not always first). A batch then pads to a length near its sequences' own,
    not to the longest of `batch_size` drawn at random; ``groups=1`` gives the batches of `order`
    unchanged.

    Args:
        order: ``[N]`` indices of the sequences, already shuffled.
        lengths: ``[N_all]`` lengths, read at `order`.
        batch_size: sequences per batch.
        groups: batches per sorted run (>= 1).
        seed: seed of the batches' order (groups > 1).

    Returns:
        A list of index arrays, one per batch.
    """
    if groups < 1:
        raise ValueError(f"length_groups must be >= 1, got {groups}")
    order = np.asarray(order)
    if groups == 1:
        return [order[i : i + batch_size] for i in range(0, len(order), batch_size)]
    run = groups * batch_size
    out = []
    for start in range(0, len(order), run):
        part = order[start : start + run]
        part = part[np.argsort(np.asarray(lengths)[part], kind="stable")]
        out += [part[i : i + batch_size] for i in range(0, len(part), batch_size)]
    perm = np.random.default_rng([int(seed or 0), 7]).permutation(len(out))
    return [out[i] for i in perm]


def iterate_batches(
    data: Any, batch_size: int, shuffle: bool = False, seed: int | None = None, length_groups: int = 1
) -> Iterator[dict[str, torch.Tensor]]:
    """Minibatches of a ``HapticDataset`` or of one batch dict.

    Args:
        data: anything with ``.batches(batch_size, shuffle, seed)`` (a
            ``HapticDataset``), or a dict with ``obs [N,T,D]``, ``actions [N,T]``,
            ``rewards [N,T]`` and ``mask`` or ``lengths``.
        batch_size: sequences per batch.
        shuffle: permute the sequences (seeded).
        seed: seed of the permutation.
        length_groups: sort the sequences of every this many batches by length (`length_grouped`,
            with `shuffle` only); 1 = the batches of the permutation as they are.

    Yields:
        Dicts with ``obs``, ``actions``, ``rewards``, ``mask``, ``lengths``,
        trimmed to the longest sequence of the batch.
    """
    import torch

    groups = length_groups if shuffle else 1
    if not isinstance(data, Mapping):
        if groups == 1:  # any object with `.batches` (the dataset's own shuffling)
            yield from data.batches(batch_size, shuffle=shuffle, seed=seed)
        else:
            yield from data.batches(batch_size, shuffle=shuffle, seed=seed, length_groups=groups)
        return
    mask = batch_mask(data)
    n = mask.shape[0]
    if shuffle:
        order = torch.randperm(n, generator=torch.Generator().manual_seed(int(seed or 0))).numpy()
    else:
        order = np.arange(n)
    for sel in length_grouped(order, mask.sum(1).numpy(), batch_size, groups, seed):
        idx = torch.as_tensor(sel)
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
