"""Field checks of `HapticDataset`: every error is one line naming the source and the field.

Everything here is private to the data layer (`dataset.py`, `npzfile.py`, `splits.py`) except
`DatasetError` (re-exported by ``haptic_click.data``).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from functools import reduce
from typing import Any

import numpy as np

ARRAYS = ("obs", "actions", "rewards", "lengths", "success")
"""The arrays every dataset has (the constructor's first arguments, the file's top-level keys)."""
TRUTH_PREFIX = "truth/"
"""Key prefix of the truth fields in error messages and files (``truth/click_step``)."""

_TRUE = ("1", "true", "t", "yes", "y")
_FALSE = ("0", "false", "f", "no", "n")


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


def bool_field(src, field, x, shape):
    """Booleans ``[N]`` from bools, 0/1 or text (``1/0``, ``true/false``, ``yes/no``, any case).

    Text is what a CSV gives; anything else in it is an error naming the value and episode.
    """
    if x.dtype.kind in "US":
        text = np.char.lower(np.char.strip(x.astype(str)))
        yes, no = np.isin(text, _TRUE), np.isin(text, _FALSE)
        if x.shape == shape:
            _check_values(src, field, x, yes | no, "booleans (1/0, true/false or yes/no)")
        x = yes
    return _int_field(src, field, x, shape, 0, 1, "booleans (or 0/1)", kinds="biu")


def action_field(src, x, N, T, n_actions, lens):
    """Validate actions: discrete phases ``[N, T]`` or continuous vectors ``[N, T, A]``.

    Returns:
        ``(actions, n_actions)``: int64 ``[N, T]`` and the number of phases, or float32
        ``[N, T, A]`` and ``A``.
    """
    if x.ndim == 3:
        if x.shape[:2] != (N, T) or x.shape[2] < 1:
            raise _err(
                src,
                "actions",
                f"expected shape [N, T, A] = [{N}, {T}, A >= 1] for continuous actions, got {list(x.shape)}",
            )
        if x.dtype.kind not in "fiu":
            raise _err(src, "actions", f"continuous actions must be numbers, got dtype {x.dtype}")
        with np.errstate(over="ignore"):
            x = x.astype(np.float32)
        _check_values(src, "actions", x, np.isfinite(x), "finite (as float32)", lens)
        if n_actions is not None and n_actions != x.shape[2]:
            raise _err(
                src,
                "n_actions",
                f"{n_actions!r} given, but the continuous actions have width "
                f"{x.shape[2]} (pass n_actions=None or {x.shape[2]})",
            )
        return x, int(x.shape[2])
    if isinstance(n_actions, (bool, np.bool_)) or not isinstance(n_actions, (int, np.integer)) or n_actions < 1:
        raise _err(src, "n_actions", f"expected an integer >= 1 (the number of phases), got {n_actions!r}")
    try:
        a = _int_field(src, "actions", x, (N, T), 0, n_actions - 1, f"in [0, {n_actions})", lens)
    except DatasetError as e:
        if "integers" not in str(e) and "[N, T]" not in str(e):
            raise
        raise DatasetError(
            f"{e}; phases are integers [N, T], continuous actions (e.g. joint velocities) go as floats [N, T, A]"
        ) from None
    return a.astype(np.int64), int(n_actions)


def _json_default(o):
    if isinstance(o, np.generic | np.ndarray):
        return o.tolist()
    raise TypeError(f"Object of type {type(o).__name__} is not JSON serializable")


def json_meta(src, meta) -> dict:
    """``meta`` as its JSON round trip (numpy scalars and arrays become Python numbers and lists)."""
    try:
        out = json.loads(json.dumps({} if meta is None else meta, allow_nan=False, default=_json_default))
    except (TypeError, ValueError) as e:
        raise _err(src, "meta", f"must be JSON-serialisable ({e})") from e
    if not isinstance(out, dict):
        raise _err(src, "meta", f"expected a dict, got {type(meta).__name__}")
    return out


def truth_field(src: str, truth, N: int, T: int, lens: np.ndarray) -> dict[str, np.ndarray]:
    """The validated ``truth`` dict of a dataset: name -> ``[N]`` or ``[N, T]`` bools, numbers or strings."""
    if not isinstance(truth, Mapping | None):
        raise _err(src, "truth", f"expected a dict of arrays, got {type(truth).__name__}")
    out = {}
    for key, value in (truth or {}).items():
        field = f"{TRUTH_PREFIX}{key}"
        if not isinstance(key, str) or not key:
            raise _err(src, field, "names must be non-empty strings")
        try:
            v = np.array(value)
        except (ValueError, TypeError) as e:
            raise _err(src, field, f"not a rectangular array ({e})") from e
        if v.dtype.kind not in "biufU":
            raise _err(
                src,
                field,
                f"expected bools, numbers or unicode strings, got dtype {v.dtype} (object arrays are not allowed)",
            )
        if v.shape not in ((N,), (N, T)):
            raise _err(src, field, f"expected shape [N] = [{N}] or [N, T] = [{N}, {T}], got {list(v.shape)}")
        if v.dtype.kind == "f":
            _check_values(src, field, v, np.isfinite(v), "finite", lens)
        out[key] = v
    return out


def pad_ragged(src: str, obs, actions, rewards, truth):
    """Ragged episodes (lists of ``[T_i, ...]``) padded with zeros to the longest, for `from_arrays`.

    Returns:
        ``(obs [N, T, D], actions, rewards (or None), truth, lengths [N])``; per-episode truth passes through.
    """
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
    truth = {
        k: _pad(src, TRUTH_PREFIX + k, v, lengths, T)
        if isinstance(v, list | tuple) and all(np.ndim(e) >= 1 for e in v)
        else v
        for k, v in (truth or {}).items()
    }
    return obs, actions, rewards, truth, lengths


def guess_n_actions(actions) -> int | None:
    """`from_arrays` without ``n_actions``: ``max(actions) + 1`` phases, said in a warning; None for
    continuous actions ``[N, T, A]``; 1 for bad actions (their error comes from the checks)."""
    a = np.asarray(actions)
    if a.ndim == 3:
        return None
    ok = a.size and a.dtype.kind in "iuf" and np.isfinite(a).all()
    n_actions = max(int(np.floor(a.max())) + 1, 1) if ok else 1
    if ok:
        warnings.warn(
            f"from_arrays: n_actions not given; using max(actions) + 1 = {n_actions} "
            "phases (pass n_actions= to state it)",
            stacklevel=3,
        )
    return n_actions


def check_fields(src: str, obs, actions, rewards, lengths, success, truth, meta, n_actions) -> dict[str, Any]:
    """Every field of a `HapticDataset`, validated and cast (the constructor's arguments, documented there).

    Returns:
        ``{"obs", "actions", "n_actions", "rewards", "lengths", "success", "truth", "meta"}``:
        float32 obs, int64/float32 actions, int8 rewards, int64 lengths, bool success.

    Raises:
        DatasetError: naming `src` and the field.
    """
    arr = {}
    for name, value in zip(ARRAYS, (obs, actions, rewards, lengths, success)):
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
    lens = _int_field(src, "lengths", arr["lengths"], (N,), 1, T, f"in [1, T={T}]").astype(np.int64)
    with np.errstate(over="ignore"):
        x = x.astype(np.float32)
    _check_values(src, "obs", x, np.isfinite(x), "finite (as float32)", lens)
    acts, n_actions = action_field(src, arr["actions"], N, T, n_actions, lens)
    labels = "in {-1, 0, 1} (the expert labels; other per-step or per-recording values belong in truth)"
    r = _int_field(src, "rewards", arr["rewards"], (N, T), -1, 1, labels, lens)
    return {
        "obs": x,
        "actions": acts,
        "n_actions": n_actions,
        "rewards": r.astype(np.int8),
        "lengths": lens,
        "success": bool_field(src, "success", arr["success"], (N,)).astype(bool),
        "truth": truth_field(src, truth, N, T, lens),
        "meta": json_meta(src, meta),
    }
