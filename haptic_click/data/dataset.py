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
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .check import (  # noqa: F401  (DatasetError is re-exported: its home for users)
    DatasetError,
    _check_values,
    _err,
    _int_field,
    _kind,
    _pad,
    _pad_time,
    _scalar_int,
    action_field,
    bool_field,
    json_meta,
)
from .npzfile import read_npz, save_npz

if TYPE_CHECKING:  # torch loads only when batches are asked for: the simulator needs numpy alone
    import torch

SCHEMA_VERSION = 1
_ARRAYS = ("obs", "actions", "rewards", "lengths", "success")
_TRUTH = "truth/"


class HapticDataset:
    """Episodes of tactile observations with actions, expert rewards and optional ground truth.

    Args:
        obs: observations, float-castable, ``[N, T, D]`` (any width; 44 for the simulator).
        actions: discrete phases, integers in ``[0, n_actions)``, ``[N, T]``; or continuous
            actions (e.g. the robot's joint or end-effector velocities), floats ``[N, T, A]``.
        rewards: expert labels, integers in {-1, 0, 1}, ``[N, T]``.
        lengths: valid steps per episode, integers in ``[1, T]``, ``[N]``.
        success: whether each episode succeeded, ``[N]``: booleans, 0/1, or text
            (``1/0``, ``true/false``, ``yes/no``, as read from a CSV).
        truth: per-episode or per-step extra fields (ground truth, recording names, flags such
            as "dropped"; models never read them): name -> ``[N]`` or ``[N, T]`` array of
            bools, numbers or unicode strings (no object arrays).
        meta: JSON-serialisable dict, e.g. ``{"knob": "fan", "seed": 0}``; kept as its JSON
            round trip (tuples become lists; numpy scalars and arrays become numbers and lists).
        n_actions: discrete actions: the number of phases (3 for the knob task: hold, rotate,
            stop); continuous actions: ``A`` or None.
        source: the name error messages give (the file path when loading).

    All arrays are copies of the inputs.

    Attributes:
        obs: float32 ``[N, T, D]``.
        actions: int64 ``[N, T]`` (discrete) or float32 ``[N, T, A]`` (continuous).
        rewards: int8 ``[N, T]``.
        lengths: int64 ``[N]``.
        success: bool ``[N]``.
        truth: dict of ground-truth arrays.
        meta: JSON-serialisable dict.
        n_actions: number of phases, or the width ``A`` of continuous actions (what the
            models embed: a one-hot of ``n_actions`` values, or the vector itself).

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
        self.actions, self.n_actions = action_field(src, arr["actions"], N, T, n_actions, lens)
        r = _int_field(src, "rewards", arr["rewards"], (N, T), -1, 1, "in {-1, 0, 1} (the expert labels; "
                       "other per-step or per-recording values belong in truth)", lens)
        self.obs, self.lengths = x, lens
        self.rewards = r.astype(np.int8)
        self.success = bool_field(src, "success", arr["success"], (N,)).astype(bool)
        self.truth = self._check_truth(src, truth, N, T, lens)
        self.meta = json_meta(src, meta)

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
            actions: a list of ``[T_i]`` arrays of phases (or ``[T_i, A]`` of continuous
                actions), or ``[N, T]`` (or ``[N, T, A]``).
            rewards: like ``actions``; default all 0.
            success: ``[N]``; default all False (never guessed from the rewards).
            truth: name -> ``[N]`` per episode, or per step: a list of ``[T_i]`` arrays
                (ragged) or ``[N, T]`` (padded).
            meta: JSON-serialisable dict.
            n_actions: the number of phases; if not given, ``max(actions) + 1`` is used and
                a warning says so (a phase never recorded would be missed). Continuous
                actions: ``A``, from their width.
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
        a = np.asarray(actions)
        if n_actions is None and a.ndim != 3:  # bad actions get n_actions=1 and a clear error below
            ok = a.size and a.dtype.kind in "iuf" and np.isfinite(a).all()
            n_actions = max(int(np.floor(a.max())) + 1, 1) if ok else 1
            if ok:
                warnings.warn(f"from_arrays: n_actions not given; using max(actions) + 1 = {n_actions} "
                              "phases (pass n_actions= to state it)", stacklevel=2)
        return cls(obs, actions, rewards, lengths, success, truth, meta, n_actions)

    @classmethod
    def from_csv(cls, path: str | os.PathLike, obs: str | Sequence[str], actions: str | Sequence[str],
                 **options: Any) -> HapticDataset:
        """Import your own recordings from CSV files (standard library ``csv``, no pandas).

        A thin front of `haptic_click.recordings.load_recordings`, which documents the layouts
        (one CSV per recording, or a folder per recording whose CSVs are joined by row), the
        column patterns (names or globs such as ``"txl*"``), the alignment rule, resampling and
        the removal of repeated sensor rows.

        Args:
            path: a CSV file, a folder of CSV files, or a folder of recording folders.
            obs: observation columns: comma-separated names or glob patterns, or a list.
            actions: action columns (continuous by default, ``[T, A]`` floats).
            **options: the keyword arguments of `~haptic_click.recordings.load_recordings`.

        Returns:
            The dataset, observations as recorded (normalise with `haptic_click.normalise`).
        """
        from .recordings import load_recordings

        return load_recordings(path, obs, actions, **options)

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
    def continuous_actions(self) -> bool:
        """True when the actions are float vectors ``[N, T, A]``, False for phases ``[N, T]``."""
        return self.actions.ndim == 3

    @property
    def action_kind(self) -> str:
        """``"continuous"`` or ``"discrete"`` (see `continuous_actions`)."""
        return "continuous" if self.continuous_actions else "discrete"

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

    def with_obs(self, obs) -> HapticDataset:
        """The same episodes with other observations (e.g. normalised): ``[N, T, D']``, any ``D'``.

        Everything else (actions, rewards, lengths, success, truth, meta) is kept; the result is
        validated like any dataset (padding included).
        """
        return HapticDataset(obs, self.actions, self.rewards, self.lengths, self.success, self.truth,
                             self.meta, self.n_actions)

    def split(self, val_fraction: float = 0.2, seed: int | np.random.Generator | None = 0,
              by: str | None = None) -> tuple[HapticDataset, HapticDataset]:
        """Split by episode into ``(train, val)``, keeping the success ratio in both parts.

        ``round(val_fraction * N)`` episodes (at least 1, at most ``N - 1``) go to ``val``;
        each part keeps the original episode order. The same seed gives the same split.

        Args:
            val_fraction: share of the episodes held out, in (0, 1).
            seed: int, Generator or None.
            by: a per-episode truth field (``[N]``, e.g. ``"recording"`` for windows cut
                from long recordings): whole groups go to one side, never both. Groups are
                drawn in a seeded order until ``val`` holds at least ``round(val_fraction * N)``
                episodes (at least one group on each side); the success ratio is not kept.

        Raises:
            ValueError: a bad fraction, fewer than 2 episodes (or groups), or an unknown field.
        """
        n = len(self)
        if not 0 < val_fraction < 1 or n < 2:
            raise ValueError(f"split needs 0 < val_fraction < 1 and >= 2 episodes, got "
                             f"{val_fraction} and {n}")
        rng = np.random.default_rng(seed)
        n_val = int(np.clip(round(val_fraction * n), 1, n - 1))
        if by is not None:
            val = self._group_val(by, n_val, rng)
        else:
            succ, fail = np.flatnonzero(self.success), np.flatnonzero(~self.success)
            k = int(np.clip(round(n_val * len(succ) / n), n_val - min(len(fail), n_val),
                            min(len(succ), n_val)))
            val = np.sort(np.concatenate([rng.choice(succ, k, replace=False),
                                          rng.choice(fail, n_val - k, replace=False)]))
        return self.subset(np.setdiff1d(np.arange(n), val)), self.subset(val)

    def _group_val(self, by: str, n_val: int, rng: np.random.Generator) -> np.ndarray:
        """Episodes of whole groups of ``truth[by]`` for `split`, sorted."""
        if by not in self.truth or self.truth[by].ndim != 1:
            have = ", ".join(k for k, v in sorted(self.truth.items()) if v.ndim == 1) or "none"
            raise ValueError(f"split(by={by!r}): no per-episode truth field {by!r} (per-episode fields: {have})")
        groups, inverse = np.unique(self.truth[by], return_inverse=True)
        if len(groups) < 2:
            raise ValueError(f"split(by={by!r}): needs >= 2 groups, got {len(groups)}")
        sizes = np.bincount(inverse, minlength=len(groups))
        order = rng.permutation(len(groups))
        take = np.searchsorted(np.cumsum(sizes[order]), n_val) + 1  # groups until val holds n_val
        chosen = order[: int(np.clip(take, 1, len(groups) - 1))]
        return np.flatnonzero(np.isin(inverse, chosen))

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
                                ("actions", d.action_kind, first.action_kind),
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
            ``{"obs": float32 [B, L, D], "actions": int64 [B, L] (or float32 [B, L, A]),
            "rewards": int64 [B, L],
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
                "obs_dim": self.obs_dim, "actions": self.action_kind, "n_actions": self.n_actions,
                "truth": sorted(self.truth), "meta": self.meta}

    def __repr__(self) -> str:
        return f"HapticDataset({', '.join(f'{k}={v!r}' for k, v in self.summary().items())})"
