"""Splitting a dataset by episode (or by group) and joining datasets: the index work of
`HapticDataset.split` and `HapticDataset.concat`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .check import ARRAYS, TRUTH_PREFIX, _err, _kind, _pad_time

if TYPE_CHECKING:
    from .dataset import HapticDataset


def split_indices(
    ds: "HapticDataset", val_fraction: float, seed: int | np.random.Generator | None, by: str | None
) -> tuple[np.ndarray, np.ndarray]:
    """Sorted episode indices ``(train, val)`` of `HapticDataset.split` (which documents the rule).

    Raises:
        ValueError: a bad fraction, fewer than 2 episodes (or groups), or an unknown field.
    """
    n = len(ds)
    if not 0 < val_fraction < 1 or n < 2:
        raise ValueError(f"split needs 0 < val_fraction < 1 and >= 2 episodes, got {val_fraction} and {n}")
    rng = np.random.default_rng(seed)
    n_val = int(np.clip(round(val_fraction * n), 1, n - 1))
    if by is not None:
        val = _group_val(ds, by, n_val, rng)
    else:
        succ, fail = np.flatnonzero(ds.success), np.flatnonzero(~ds.success)
        k = int(np.clip(round(n_val * len(succ) / n), n_val - min(len(fail), n_val), min(len(succ), n_val)))
        val = np.sort(np.concatenate([rng.choice(succ, k, replace=False), rng.choice(fail, n_val - k, replace=False)]))
    return np.setdiff1d(np.arange(n), val), val


def _group_val(ds: "HapticDataset", by: str, n_val: int, rng: np.random.Generator) -> np.ndarray:
    """Episodes of whole groups of ``truth[by]`` for `split`, sorted."""
    if by not in ds.truth or ds.truth[by].ndim != 1:
        have = ", ".join(k for k, v in sorted(ds.truth.items()) if v.ndim == 1) or "none"
        raise ValueError(f"split(by={by!r}): no per-episode truth field {by!r} (per-episode fields: {have})")
    groups, inverse = np.unique(ds.truth[by], return_inverse=True)
    if len(groups) < 2:
        raise ValueError(f"split(by={by!r}): needs >= 2 groups, got {len(groups)}")
    sizes = np.bincount(inverse, minlength=len(groups))
    order = rng.permutation(len(groups))
    take = np.searchsorted(np.cumsum(sizes[order]), n_val) + 1  # groups until val holds n_val
    chosen = order[: int(np.clip(take, 1, len(groups) - 1))]
    return np.flatnonzero(np.isin(inverse, chosen))


def concat_fields(datasets: Sequence["HapticDataset"]) -> dict[str, Any]:
    """The keyword arguments of `HapticDataset` joining `datasets` (`HapticDataset.concat`).

    Raises:
        ValueError: no datasets.
        DatasetError: datasets of different widths, action kinds, phase counts or truth fields.
    """
    ds = list(datasets)
    if not ds:
        raise ValueError("concat needs at least one dataset")
    src, first = "<concat>", ds[0]
    for j, d in enumerate(ds[1:], 1):
        for field, a, b in (
            ("obs", d.obs_dim, first.obs_dim),
            ("actions", d.action_kind, first.action_kind),
            ("n_actions", d.n_actions, first.n_actions),
            ("truth", sorted(d.truth), sorted(first.truth)),
        ):
            if a != b:
                raise _err(src, field, f"dataset {j} has {a}, dataset 0 has {b}")
        for k, v in d.truth.items():
            w = first.truth[k]
            if v.ndim != w.ndim or _kind(v) != _kind(w):
                raise _err(
                    src,
                    TRUTH_PREFIX + k,
                    f"dataset {j} has {v.dtype} {list(v.shape)}, dataset 0 has {w.dtype} {list(w.shape)}",
                )
    T = max(d.padded_length for d in ds)

    def cat(arrays):
        return np.concatenate([_pad_time(x, T) if x.ndim >= 2 else x for x in arrays])

    truth = {k: cat([d.truth[k] for d in ds]) for k in first.truth}
    meta = first.meta if all(d.meta == first.meta for d in ds) else {"parts": [d.meta for d in ds]}
    return {
        **{name: cat([getattr(d, name) for d in ds]) for name in ARRAYS},
        "truth": truth,
        "meta": meta,
        "n_actions": first.n_actions,
    }
