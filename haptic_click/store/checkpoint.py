"""One checkpoint format for every learned object: representations and Q-networks.

A checkpoint is a ``torch.save`` dict read back with ``weights_only=True``
(no pickle code runs on load)::

    {"format": "haptic_click.checkpoint", "schema_version": 1,
     "kind": "representation" | "q_network", "class": "HapticPOMDP", "config": {...},
     "dims": {...}, "state_dict": {...}, "extra": {...}}

It is serialised in memory and written through `fileio.atomic_write_bytes`,
so a full disk is a `DiskFullError` naming the file and an interrupted save
leaves the old file. Every problem on the way back in is a `CheckpointError`
naming the file.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from .fileio import atomic_write_bytes

if TYPE_CHECKING:
    from ..models import Representation
    from ..models.qnetwork import QEnsemble, QNetwork

SCHEMA_VERSION = 1
FORMAT = "haptic_click.checkpoint"
KINDS = ("representation", "q_network")


class CheckpointError(ValueError):
    """A checkpoint is unreadable, of another schema, kind, class or configuration."""


def _write(
    path: str | os.PathLike,
    kind: str,
    obj: torch.nn.Module,
    dims: dict[str, int],
    extra: Mapping[str, Any] | None,
    overwrite: bool,
) -> Path:
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists (pass overwrite=True to replace it)")
    try:
        extra = json.loads(json.dumps(dict(extra or {})))
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"checkpoint extra must be JSON-serialisable: {err}") from None
    payload = {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "kind": kind,
        "class": type(obj).__name__,
        "config": obj.config,
        "dims": dims,
        "state_dict": {k: v.detach().cpu().clone() for k, v in obj.state_dict().items()},
        "extra": extra,
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    return atomic_write_bytes(path, buf.getvalue(), overwrite)


def read_checkpoint(path: str | os.PathLike, kind: str | None = None) -> dict[str, Any]:
    """Load and validate a checkpoint's payload without building anything.

    Args:
        path: the file.
        kind: the kind it must hold (``"representation"`` or ``"q_network"``); None = any.

    Returns:
        Dict with ``kind``, ``class``, ``config``, ``dims``, ``state_dict``, ``extra``, ``schema_version``.

    Raises:
        FileNotFoundError: no such file.
        CheckpointError: unreadable, not a checkpoint, another schema version or kind.
    """
    path = Path(path)
    what = "Q-network checkpoint" if kind == "q_network" else "checkpoint"
    if not path.is_file():
        raise FileNotFoundError(f"no {what} at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types on a corrupted or unsafe file
        raise CheckpointError(f"{path} is not a readable {what} ({type(err).__name__})") from None
    if isinstance(payload, dict) and payload.get("kind") == "QNetwork" and "format" not in payload:
        payload = _legacy_q(payload)  # the Q-network format of haptic_click <= 0.1.0
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a haptic_click {what}")
    if payload.get("schema_version") != SCHEMA_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint schema {payload.get('schema_version')!r}, this version reads {SCHEMA_VERSION}"
        )
    payload.setdefault("kind", "representation")  # schema 1 files written before the kind field
    if kind is not None and payload["kind"] != kind:
        raise CheckpointError(f"{path} holds a {payload['kind']} checkpoint, not a {what}")
    return payload


def _legacy_q(blob: dict[str, Any]) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "kind": "q_network",
        "class": "QNetwork",
        "config": blob.get("config"),
        "dims": None,
        "state_dict": blob.get("state_dict"),
        "extra": {},
    }


def _build(path: Path, cls: type, payload: dict[str, Any]):
    try:
        obj = cls(**dict(payload["config"]))
        obj.load_state_dict(payload["state_dict"], strict=True)
    except (TypeError, RuntimeError, ValueError, AttributeError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        what = "Q-network checkpoint" if payload.get("kind") == "q_network" else "checkpoint"
        raise CheckpointError(f"{path}: {what} weights/config do not fit {cls.__name__}: {first}") from None
    return obj.eval()


# -- representations -----------------------------------------------------------------


def _dims(model) -> dict[str, int]:
    return {"obs_dim": model.obs_dim, "n_actions": model.n_actions, "feature_dim": model.feature_dim}


def save_checkpoint(
    model: "Representation", path: str | os.PathLike, extra: Mapping[str, Any] | None = None, overwrite: bool = False
) -> Path:
    """Write a representation (weights, class, constructor config, dims) atomically.

    Args:
        model: the model.
        path: target file (parents are created).
        extra: JSON-serialisable metadata (history, data description, ...).
        overwrite: replace an existing file.

    Returns:
        The path written.

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
        CheckpointError: ``extra`` is not JSON-serialisable.
        DiskFullError: the device filled up.
    """
    return _write(path, "representation", model, _dims(model), extra, overwrite)


def load_checkpoint(
    path: str | os.PathLike, expect_class: type | str | None = None, expect_config: Mapping[str, Any] | None = None
) -> "Representation":
    """Rebuild a representation from `save_checkpoint` (``torch.load(weights_only=True)``).

    Args:
        path: checkpoint file.
        expect_class: class (or class name) the checkpoint must hold.
        expect_config: constructor settings the checkpoint must match (a subset).

    Returns:
        The model, in eval mode.

    Raises:
        FileNotFoundError: no such file.
        CheckpointError: corrupted, another schema, kind, class or configuration, or
            weights that do not fit the configuration.
    """
    path = Path(path)
    payload = read_checkpoint(path, kind="representation")
    name, config = payload["class"], dict(payload["config"])
    if expect_class is not None:
        want = expect_class if isinstance(expect_class, str) else expect_class.__name__
        if name != want:
            raise CheckpointError(f"{path} holds a {name}, expected a {want}")
    if expect_config is not None:
        diff = {k: (config.get(k), v) for k, v in expect_config.items() if config.get(k) != v}
        if diff:
            text = ", ".join(f"{k}={a!r} (expected {b!r})" for k, (a, b) in diff.items())
            raise CheckpointError(f"{path} has another configuration: {text}")
    from ..models import model_class

    try:
        cls = model_class(name)
    except KeyError:
        raise CheckpointError(f"{path} holds an unknown model class {name!r}") from None
    model = _build(path, cls, payload)
    if _dims(model) != payload.get("dims"):
        raise CheckpointError(f"{path}: dims {payload.get('dims')} do not match the rebuilt {_dims(model)}")
    return model


# -- Q-networks ----------------------------------------------------------------------


def save_q(q: "QNetwork | QEnsemble", path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write a Q-network (config + weights) atomically; refuses to overwrite unless asked.

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
        DiskFullError: the device filled up.
    """
    return _write(path, "q_network", q, dict(q.config), None, overwrite)


def load_q(path: str | os.PathLike) -> "QNetwork":
    """Read a Q-network (or a `QEnsemble`) written by `save_q` (``weights_only``), in eval mode.

    Raises:
        FileNotFoundError: no such file.
        CheckpointError: unreadable, not a Q-network, or weights that do not fit.
    """
    from ..models.qnetwork import QEnsemble, QNetwork

    path = Path(path)
    payload = read_checkpoint(path, kind="q_network")
    classes = {"QNetwork": QNetwork, "QEnsemble": QEnsemble}
    if payload.get("class") not in classes:
        raise CheckpointError(f"{path} holds an unknown Q-network class {payload.get('class')!r}")
    return _build(path, classes[payload["class"]], payload)
