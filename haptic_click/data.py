"""HapticDataset: padded tactile episodes, phases, expert labels and ground truth.

Row ``t`` of an episode follows the package's time convention: phase ``a_t`` was executed for 50 ms, then ``o_t``
was read and ``r_t`` is the expert label; row 0 is the reset frame with ``a_0 = 0``. Episodes
are padded to a common length ``T`` and only the first ``lengths[i]`` rows of episode ``i`` are
data: use `mask` (or a batch's ``"mask"``), never the padding. Padding is
never "fixed" (nothing is zeroed, truncated or clipped behind your back), but it must still hold
*valid* values (finite observations, actions in range, rewards in {-1, 0, 1}) so that a model
that embeds padded actions cannot crash; `from_arrays` pads with zeros.

File format: ``.npz`` without pickle, schema version :data:`SCHEMA_VERSION`, keys
``schema_version`` (int64 []), ``n_actions`` (int64 []), ``meta`` (unicode [], JSON text),
``obs actions rewards lengths success`` (as the attributes) and ``truth/<name>``. Zip entries
carry a fixed timestamp, so saving the same dataset twice gives identical bytes.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping, Sequence
from functools import reduce
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .npzfile import read_npz, save_npz

if TYPE_CHECKING:  # torch loads only when batches are asked for: the simulator needs numpy alone
    import torch

SCHEMA_VERSION = 1
_ARRAYS = ("obs", "actions", "rewards", "lengths", "success")
_TRUTH = "truth/"


class DatasetError(ValueError):
    """Bad dataset content; the message names the source (a file or ``<arrays>``) and field."""


def _err(src: str, field: str, msg: str) -> DatasetError:
    return DatasetError(f"{src}: field '{field}': {msg}")


def _check_values(src, field, x, ok, expect, lengths=None):
    """Raise naming the first element of ``x`` where ``ok`` is False, with its position."""
    if ok.all():
        return
    loc = np.argwhere(~ok)[0]
    where = ", ".join(f"{n} {i}" for n, i in zip(("episode", "step", "channel"), loc.tolist()))
    if lengths is not None and len(loc) >= 2 and loc[1] >= lengths[loc[0]]:
        where += f", beyond length {lengths[loc[0]]}: padding must hold valid values too, e.g. 0"
    raise _err(src, field, f"values must be {expect}, found {x[tuple(loc)].item()!r} ({where})")


def _int_field(src, field, x, shape, lo, hi, expect, lengths=None, kinds="iu"):
    """Check shape, integer values (integer dtype or whole floats) and range [lo, hi] of x."""
    if x.shape != shape:
        names = "[N]" if len(shape) == 1 else "[N, T]"
        raise _err(src, field, f"expected shape {names} = {list(shape)}, got {list(x.shape)}")
    if x.dtype.kind == "f":
        with np.errstate(invalid="ignore"):
            whole = np.isfinite(x) & (x == np.round(x))
        _check_values(src, field, x, whole, "integers", lengths)
    elif x.dtype.kind not in kinds:
        what = "booleans" if "b" in kinds else "integers"
        raise _err(src, field, f"expected {what}, got dtype {x.dtype}")
    _check_values(src, field, x, (x >= lo) & (x <= hi), expect, lengths)
    return x


def _scalar_int(src, field, x):
    if x.shape != () or x.dtype.kind not in "iu":
        raise _err(src, field, f"expected an integer scalar, got {x.dtype} {list(x.shape)}")
    return int(x)


def _pad(src, field, seqs, lens, T):
    """Stack per-episode arrays ``[T_i, ...]`` into ``[N, T, ...]``, padding with zeros."""
    seqs = [np.asarray(s) for s in seqs]
    if len(seqs) != len(lens):
        raise _err(src, field, f"expected {len(lens)} episodes like obs, got {len(seqs)}")
    tail = seqs[0].shape[1:]
    for i, s in enumerate(seqs):
        if s.ndim < 1 or len(s) != lens[i] or s.shape[1:] != tail:
            want = [int(lens[i]), *tail]
            raise _err(src, field, f"episode {i}: expected shape {want}, got {list(s.shape)}")
    try:
        dtype = reduce(np.promote_types, {s.dtype for s in seqs})
    except TypeError as e:
        raise _err(src, field, f"episodes have incompatible dtypes ({e})") from e
    out = np.zeros((len(seqs), T, *tail), dtype)
    for i, s in enumerate(seqs):
        out[i, : len(s)] = s
    return out


def _pad_time(x: np.ndarray, T: int) -> np.ndarray:
    out = np.zeros((x.shape[0], T, *x.shape[2:]), x.dtype)
    out[:, : x.shape[1]] = x
    return out


def _kind(x: np.ndarray) -> str:
    """Dtype family for concat: numbers mix; bools and strings only with themselves."""
    return "number" if x.dtype.kind in "iuf" else x.dtype.kind


class HapticDataset:
    """Episodes of tactile observations with phases, expert rewards and optional ground truth.

    Args:
        obs: observations, float-castable, ``[N, T, D]`` (any width; 44 for the simulator).
        actions: phases, integers in ``[0, n_actions)``, ``[N, T]``.
        rewards: expert labels, integers in {-1, 0, 1}, ``[N, T]``.
        lengths: valid steps per episode, integers in ``[1, T]``, ``[N]``.
        success: whether each episode succeeded, booleans (or 0/1), ``[N]``.
        truth: ground truth for analysis only (models never read it): name -> ``[N]`` or
            ``[N, T]`` array of bools, numbers or unicode strings (no object arrays).
        meta: JSON-serialisable dict, e.g. ``{"knob": "fan", "seed": 0}``; kept as its JSON
            round trip (tuples become lists; numpy scalars are rejected).
        n_actions: number of phases (3 for the knob task: hold, rotate, stop).
        source: the name error messages give (the file path when loading).

    All arrays are copies of the inputs.

    Attributes:
        obs: float32 ``[N, T, D]``.
        actions: int64 ``[N, T]``.
        rewards: int8 ``[N, T]``.
        lengths: int64 ``[N]``.
        success: bool ``[N]``.
        truth: dict of ground-truth arrays.
        meta: JSON-serialisable dict.
        n_actions: number of actions.

    Raises:
        DatasetError: a missing field, wrong shape or dtype, NaN/inf, or out-of-range value.
    """

    def __init__(self, obs, actions, rewards, lengths, success, truth=None, meta=None,
                 n_actions=3, *, source: str = "<arrays>"):
        src = str(source)
        arr = {}
        for name, value in zip(_ARRAYS, (obs, actions, rewards, lengths, success)):
            if value is None:
                raise _err(src, name, "missing")
            try:
                arr[name] = np.asarray(value)
            except (ValueError, TypeError) as e:
                raise _err(src, name, f"not a rectangular array ({e})") from e
        x = arr["obs"]
        if x.ndim != 3 or 0 in x.shape:
            raise _err(src, "obs", f"expected a non-empty [N, T, D] array, got {list(x.shape)}")
        if x.dtype.kind not in "fiu":
            raise _err(src, "obs", f"expected floats, got dtype {x.dtype}")
        N, T, _ = x.shape
        lens = _int_field(src, "lengths", arr["lengths"], (N,), 1, T, f"in [1, T={T}]")
        lens = lens.astype(np.int64)
        with np.errstate(over="ignore"):
            x = x.astype(np.float32)
        _check_values(src, "obs", x, np.isfinite(x), "finite (as float32)", lens)
        if isinstance(n_actions, (bool, np.bool_)) or not isinstance(n_actions, (int, np.integer)) \
                or n_actions < 1:
            raise _err(src, "n_actions", f"expected an integer >= 1, got {n_actions!r}")
        n_actions = int(n_actions)
        a = _int_field(src, "actions", arr["actions"], (N, T), 0, n_actions - 1,
                       f"in [0, {n_actions})", lens)
        r = _int_field(src, "rewards", arr["rewards"], (N, T), -1, 1, "in {-1, 0, 1}", lens)
        s = _int_field(src, "success", arr["success"], (N,), 0, 1, "booleans (or 0/1)",
                       kinds="biu")
        self.obs, self.lengths, self.n_actions = x, lens, n_actions
        self.actions, self.rewards = a.astype(np.int64), r.astype(np.int8)
        self.success = s.astype(bool)
        self.truth = self._check_truth(src, truth, N, T, lens)
        try:
            self.meta = json.loads(json.dumps({} if meta is None else meta, allow_nan=False))
        except (TypeError, ValueError) as e:
            raise _err(src, "meta", f"must be JSON-serialisable ({e})") from e
        if not isinstance(self.meta, dict):
            raise _err(src, "meta", f"expected a dict, got {type(meta).__name__}")

    @staticmethod
    def _check_truth(src, truth, N, T, lens) -> dict[str, np.ndarray]:
        if not isinstance(truth, Mapping | None):
            raise _err(src, "truth", f"expected a dict of arrays, got {type(truth).__name__}")
        out = {}
        for key, value in (truth or {}).items():
            field = f"{_TRUTH}{key}"
            if not isinstance(key, str) or not key:
                raise _err(src, field, "names must be non-empty strings")
            try:
                v = np.array(value)
            except (ValueError, TypeError) as e:
                raise _err(src, field, f"not a rectangular array ({e})") from e
            if v.dtype.kind not in "biufU":
                raise _err(src, field, f"expected bools, numbers or unicode strings, got dtype "
                           f"{v.dtype} (object arrays are not allowed)")
            if v.shape not in ((N,), (N, T)):
                raise _err(src, field, f"expected shape [N] = [{N}] or [N, T] = [{N}, {T}], "
                           f"got {list(v.shape)}")
            if v.dtype.kind == "f":
                _check_values(src, field, v, np.isfinite(v), "finite", lens)
            out[key] = v
        return out

    @classmethod
    def from_arrays(cls, obs, actions, rewards=None, success=None, truth=None, meta=None,
                    n_actions=None, *, lengths=None) -> HapticDataset:
        """Build a dataset from your own recordings, ragged or padded, of any width ``D``.

        Args:
            obs: a list of ``[T_i, D]`` arrays (ragged), or ``[N, T, D]`` (padded).
            actions: a list of ``[T_i]`` arrays, or ``[N, T]``.
            rewards: like ``actions``; default all 0.
            success: ``[N]``; default all False (never guessed from the rewards).
            truth: name -> ``[N]`` per episode, or per step: a list of ``[T_i]`` arrays
                (ragged) or ``[N, T]`` (padded).
            meta: JSON-serialisable dict.
            n_actions: default ``max(actions) + 1`` (at least 1).
            lengths: ``[N]``, padded form only; default all ``T``.

        Returns:
            The validated dataset; ragged inputs are padded with zeros to the longest ``T_i``.
        """
        src = "<arrays>"
        if lengths is None and not (isinstance(obs, np.ndarray) and obs.ndim == 3):
            episodes = [np.asarray(o) for o in obs]
            if not episodes:
                raise _err(src, "obs", "expected at least one episode")
            for i, o in enumerate(episodes):
                if o.ndim != 2 or 0 in o.shape:
                    raise _err(src, "obs", f"episode {i}: expected [T_i, D], got {list(o.shape)}")
            lengths = np.array([len(o) for o in episodes], np.int64)
            T = int(lengths.max())
            obs = _pad(src, "obs", episodes, lengths, T)
            actions = _pad(src, "actions", actions, lengths, T)
            if rewards is not None:
                rewards = _pad(src, "rewards", rewards, lengths, T)
            truth = {k: _pad(src, _TRUTH + k, v, lengths, T)
                     if isinstance(v, list | tuple) and all(np.ndim(e) >= 1 for e in v) else v
                     for k, v in (truth or {}).items()}
        obs = np.asarray(obs)
        if obs.ndim != 3:
            raise _err(src, "obs", f"expected shape [N, T, D], got {list(obs.shape)}")
        N, T = obs.shape[:2]
        lengths = np.full(N, T, np.int64) if lengths is None else lengths
        rewards = np.zeros((N, T), np.int8) if rewards is None else rewards
        success = np.zeros(N, bool) if success is None else success
        if n_actions is None:  # bad actions get n_actions=1 here and a clear error below
            a = np.asarray(actions)
            ok = a.size and a.dtype.kind in "iuf" and np.isfinite(a).all()
            n_actions = max(int(np.floor(a.max())) + 1, 1) if ok else 1
        return cls(obs, actions, rewards, lengths, success, truth, meta, n_actions)

    # ----------------------------------------------------------------------------- files
    def save(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write to exactly ``path``, atomically (temp file in the same directory, ``os.replace``).

        Returns:
            The path written.

        Raises:
            FileExistsError: ``path`` exists and ``overwrite`` is False.
        """
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path}: already exists; pass overwrite=True to replace it")
        if not path.parent.is_dir():
            raise FileNotFoundError(f"{path}: directory {path.parent} does not exist")
        arrays = {"schema_version": np.int64(SCHEMA_VERSION), "n_actions": np.int64(self.n_actions),
                  "meta": np.array(json.dumps(self.meta, sort_keys=True)),
                  **{name: getattr(self, name) for name in _ARRAYS},
                  **{_TRUTH + k: self.truth[k] for k in sorted(self.truth)}}
        save_npz(path, arrays, overwrite)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> HapticDataset:
        """Read and validate a dataset written by `save` (``allow_pickle=False``).

        Raises:
            FileNotFoundError: no such file.
            DatasetError: not an ``.npz``, corrupted, unknown schema version, or bad content.
        """
        src = str(path)
        if not Path(path).is_file():
            raise FileNotFoundError(f"{src}: no such dataset file")
        data = read_npz(path, DatasetError)
        if "schema_version" not in data:
            raise _err(src, "schema_version", "missing (not a haptic_click dataset?)")
        version = _scalar_int(src, "schema_version", data.pop("schema_version"))
        if version != SCHEMA_VERSION:
            raise _err(src, "schema_version", f"unknown version {version} (this version of "
                       f"haptic_click reads {SCHEMA_VERSION})")
        for name in (*_ARRAYS, "n_actions"):
            if name not in data:
                raise _err(src, name, "missing")
        n_actions = _scalar_int(src, "n_actions", data.pop("n_actions"))
        meta = data.pop("meta", np.array("{}"))
        if meta.shape != () or meta.dtype.kind != "U":
            raise _err(src, "meta", f"expected a JSON string, got {meta.dtype} {list(meta.shape)}")
        try:
            meta = json.loads(meta.item())
        except ValueError as e:
            raise _err(src, "meta", f"invalid JSON ({e})") from e
        truth = {k[len(_TRUTH):]: data.pop(k) for k in sorted(data) if k.startswith(_TRUTH)}
        arrays = {name: data.pop(name) for name in _ARRAYS}
        if data:
            raise _err(src, sorted(data)[0], f"unknown field in schema version {SCHEMA_VERSION}")
        return cls(**arrays, truth=truth, meta=meta, n_actions=n_actions, source=src)

    # ---------------------------------------------------------------------------- access
    def __len__(self) -> int:
        return len(self.lengths)

    @property
    def padded_length(self) -> int:
        """``T``, the padded number of steps."""
        return self.obs.shape[1]

    @property
    def obs_dim(self) -> int:
        """``D``, the number of tactile values per step."""
        return self.obs.shape[2]

    @property
    def mask(self) -> np.ndarray:
        """bool ``[N, T]``: True on the valid steps (``t < lengths[i]``)."""
        return np.arange(self.padded_length) < self.lengths[:, None]

    def _index(self, idx) -> np.ndarray:
        sel = np.atleast_1d(np.arange(len(self))[slice(None) if idx is None else idx])
        if sel.size == 0:
            raise ValueError("empty selection: a dataset or batch needs at least one episode")
        return sel

    def subset(self, idx) -> HapticDataset:
        """Episodes ``idx`` (int, slice, index or bool array); keeps the padded length ``T``."""
        sel = self._index(idx)
        return HapticDataset(self.obs[sel], self.actions[sel], self.rewards[sel],
                             self.lengths[sel], self.success[sel],
                             {k: v[sel] for k, v in self.truth.items()}, self.meta, self.n_actions)

    __getitem__ = subset

    def split(self, val_fraction: float = 0.2, seed: int | np.random.Generator | None = 0
              ) -> tuple[HapticDataset, HapticDataset]:
        """Split by episode into ``(train, val)``, keeping the success ratio in both parts.

        ``round(val_fraction * N)`` episodes (at least 1, at most ``N - 1``) go to ``val``;
        each part keeps the original episode order. The same seed gives the same split.
        """
        n = len(self)
        if not 0 < val_fraction < 1 or n < 2:
            raise ValueError(f"split needs 0 < val_fraction < 1 and >= 2 episodes, got "
                             f"{val_fraction} and {n}")
        rng = np.random.default_rng(seed)
        n_val = int(np.clip(round(val_fraction * n), 1, n - 1))
        succ, fail = np.flatnonzero(self.success), np.flatnonzero(~self.success)
        k = int(np.clip(round(n_val * len(succ) / n), n_val - min(len(fail), n_val),
                        min(len(succ), n_val)))
        val = np.sort(np.concatenate([rng.choice(succ, k, replace=False),
                                      rng.choice(fail, n_val - k, replace=False)]))
        return self.subset(np.setdiff1d(np.arange(n), val)), self.subset(val)

    @classmethod
    def concat(cls, datasets: Sequence[HapticDataset]) -> HapticDataset:
        """Join datasets of equal ``obs_dim``, ``n_actions`` and truth names; pad to the max ``T``.

        ``meta`` is kept if all are equal, else it becomes ``{"parts": [meta, ...]}``.
        """
        ds = list(datasets)
        if not ds:
            raise ValueError("concat needs at least one dataset")
        src, first = "<concat>", ds[0]
        for j, d in enumerate(ds[1:], 1):
            for field, a, b in (("obs", d.obs_dim, first.obs_dim),
                                ("n_actions", d.n_actions, first.n_actions),
                                ("truth", sorted(d.truth), sorted(first.truth))):
                if a != b:
                    raise _err(src, field, f"dataset {j} has {a}, dataset 0 has {b}")
            for k, v in d.truth.items():
                w = first.truth[k]
                if v.ndim != w.ndim or _kind(v) != _kind(w):
                    raise _err(src, _TRUTH + k, f"dataset {j} has {v.dtype} {list(v.shape)}, "
                               f"dataset 0 has {w.dtype} {list(w.shape)}")
        T = max(d.padded_length for d in ds)

        def cat(arrays):
            return np.concatenate([_pad_time(x, T) if x.ndim >= 2 else x for x in arrays])

        truth = {k: cat([d.truth[k] for d in ds]) for k in first.truth}
        meta = first.meta if all(d.meta == first.meta for d in ds) else {
            "parts": [d.meta for d in ds]}
        return cls(*(cat([getattr(d, name) for d in ds]) for name in _ARRAYS), truth, meta,
                   first.n_actions)

    # --------------------------------------------------------------------------- batches
    def to_batch(self, idx=None) -> dict[str, torch.Tensor]:
        """Episodes ``idx`` (default all) as torch tensors, trimmed to their longest length.

        Returns:
            ``{"obs": float32 [B, L, D], "actions": int64 [B, L], "rewards": int64 [B, L],
            "mask": bool [B, L], "lengths": int64 [B]}`` with ``L = max(lengths)``; the
            tensors own fresh memory (changing them never changes the dataset).
        """
        sel = self._index(idx)
        lengths = self.lengths[sel]
        L = int(lengths.max())
        import torch

        return {"obs": torch.from_numpy(self.obs[sel, :L]),
                "actions": torch.from_numpy(self.actions[sel, :L]),
                "rewards": torch.from_numpy(self.rewards[sel, :L].astype(np.int64)),
                "mask": torch.from_numpy(np.arange(L) < lengths[:, None]),
                "lengths": torch.from_numpy(lengths)}

    def batches(self, batch_size: int, shuffle: bool = True,
                seed: int | np.random.Generator | None = None,
                drop_last: bool = False) -> Iterator[dict[str, torch.Tensor]]:
        """One pass of minibatches (dicts as in `to_batch`) over all episodes.

        Args:
            batch_size: episodes per batch (the last may be smaller unless ``drop_last``).
            shuffle: permute with ``numpy.random.default_rng(seed)``: an int seed gives the
                same order every time, a Generator a new order on every call.
            seed: int, ``numpy.random.Generator`` or None (fresh entropy).
            drop_last: skip a last, smaller batch.
        """
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        n = len(self)
        order = np.random.default_rng(seed).permutation(n) if shuffle else np.arange(n)
        stop = n - n % batch_size if drop_last else n
        return (self.to_batch(order[i:i + batch_size]) for i in range(0, stop, batch_size))

    def summary(self) -> dict[str, Any]:
        """Counts and sizes: episodes, successes, lengths, dimensions, truth names, meta."""
        return {"episodes": len(self), "successes": int(self.success.sum()),
                "failures": int((~self.success).sum()),
                "mean_length": float(self.lengths.mean()), "min_length": int(self.lengths.min()),
                "max_length": int(self.lengths.max()), "padded_length": self.padded_length,
                "obs_dim": self.obs_dim, "n_actions": self.n_actions,
                "truth": sorted(self.truth), "meta": self.meta}

    def __repr__(self) -> str:
        return f"HapticDataset({', '.join(f'{k}={v!r}' for k, v in self.summary().items())})"


# ------------------------------------------------------------------ batches of any source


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
