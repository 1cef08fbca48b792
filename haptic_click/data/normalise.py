"""Normalisers of your own observations: fitted on a training split, applied to any split or stream.

The simulator's frames come normalised (``haptic_click.sim.Normaliser``: relative to the grasp,
scaled by the stationary hold, in [-1, 1]); a real sensor's come in raw counts (thousands or
more), far from the unit scale every model here is built for. Fit a normaliser on the
*training* split only, then apply the same object to the training and held-out splits, and
to a live stream on the robot::

    train, val = data.split(0.2, seed=0)
    norm = ZScore().fit(train)            # or GraspRelative()
    train, val = norm(train), norm(val)   # HapticDataset -> HapticDataset
    live = norm.stream(batch_size=1)      # then live.step(frame [1, D]) per control step
    norm.save("run/normaliser.json")      # load_normaliser("run/normaliser.json")

* `ZScore`: ``(o - mean) / std`` per channel, over the valid training frames;
* `GraspRelative`: the paper's relative-to-grasp scaling for any width: ``(o_t - g) / scale``
  with ``g`` the episode's grasp frame (the mean of its first ``grasp_frames`` frames, taken
  causally: step ``t < grasp_frames`` uses the frames seen so far, so a stream gives the same
  numbers as a whole episode) and ``scale`` per channel, a quantile of ``|o_t - g|`` over the
  training frames.

`check_scale` measures how far observations are from that unit scale; ``train_elbo`` warns
(`ScaleWarning`) and ``haptic-click train`` refuses raw data with a hint.
"""

from __future__ import annotations

import abc
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..store.fileio import atomic_write_text

FORMAT = "haptic_click.normaliser"
SCALE_LIMIT = 20.0
"""`check_scale` flags data whose 99th percentile of ``|o|`` is above this (unit-scale models)."""


class ScaleWarning(UserWarning):
    """Observations far outside the unit scale the models are built for."""


def check_scale(data: Any, limit: float = SCALE_LIMIT) -> str | None:
    """A one-line problem with the observations' scale, or None when it is fine.

    Args:
        data: a ``HapticDataset``.
        limit: the largest 99th percentile of ``|o|`` over valid frames accepted.

    Returns:
        e.g. ``"field 'obs': 99th percentile of |value| is 5.1e+04 (raw counts?) ..."``, or None.
    """
    frames = np.abs(data.obs[data.mask])
    p99 = float(np.percentile(frames, 99)) if frames.size else 0.0
    if p99 <= limit:
        return None
    return (
        f"field 'obs': 99th percentile of |value| is {p99:.3g} (raw counts?), but the models expect values "
        f"of order 1: normalise first (haptic_click.normalise.ZScore or GraspRelative, fitted on the "
        f"training split; `haptic-click train --normalise zscore`)"
    )


class Normaliser(abc.ABC):
    """A per-channel transform of observations, fitted on training data (abstract).

    Subclasses define `fit`, `transform` (whole episodes) and the fitted state (`state`).
    """

    kind: str = ""

    @property
    def fitted(self) -> bool:
        """True after `fit` (or when loaded)."""
        return getattr(self, "_dim", None) is not None

    def _need(self, width: int) -> None:
        if not self.fitted:
            raise ValueError(f"{type(self).__name__}: not fitted (call fit(train) first)")
        if width != self._dim:
            raise ValueError(f"{type(self).__name__}: field 'obs': fitted on {self._dim} channels, got {width}")

    @abc.abstractmethod
    def fit(self, data: Any) -> Normaliser:
        """Fit on the valid frames of a training ``HapticDataset``; returns ``self``."""

    @abc.abstractmethod
    def transform(self, obs: np.ndarray) -> np.ndarray:
        """Normalise whole episodes from their first step: ``[N, T, D]`` (or ``[T, D]``) -> float32, same shape."""

    @abc.abstractmethod
    def state(self) -> dict[str, Any]:
        """The fitted settings and arrays, JSON-serialisable."""

    def __call__(self, data: Any) -> Any:
        """The dataset with normalised observations (``data.with_obs``); everything else kept."""
        return data.with_obs(self.transform(data.obs))

    def stream(self, batch_size: int = 1) -> NormaliserStream:
        """An online version for a live sensor: ``step(frame [B, D]) -> [B, D]``, one call per step."""
        return NormaliserStream(self, batch_size)

    def save(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write the fitted normaliser as JSON, atomically; never over a file without ``overwrite``."""
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path}: already exists; pass overwrite=True to replace it")
        self._need(self._dim if self.fitted else -1)
        atomic_write_text(path, json.dumps({"format": FORMAT, "kind": self.kind, **self.state()}, indent=1))
        return path


class NormaliserStream:
    """`Normaliser.transform` one step at a time (the same numbers as on whole episodes)."""

    def __init__(self, norm: Normaliser, batch_size: int):
        self.norm, self.batch_size = norm, int(batch_size)
        self.reset()

    def reset(self) -> None:
        """Start new episodes (a grasp-relative normaliser takes a new grasp frame)."""
        self.frames: list[np.ndarray] = []

    def step(self, frame: Any) -> np.ndarray:
        """``[B, D]`` raw frame -> ``[B, D]`` float32."""
        x = np.asarray(frame, np.float64).reshape(self.batch_size, -1)
        if len(self.frames) < getattr(self.norm, "grasp_frames", 0):
            self.frames.append(x)  # a grasp frame: it is also the current one
            seq = self.frames
        else:
            seq = [*self.frames, x]
        return self.norm.transform(np.stack(seq, 1))[:, -1]  # the grasp frames so far, then o_t


class ZScore(Normaliser):
    """``(o - mean) / std`` per channel, fitted on the valid training frames.

    Args:
        min_std: floor on the std (a channel that never moves is not blown up).
    """

    kind = "zscore"

    def __init__(self, min_std: float = 1e-6):
        self.min_std, self._dim = float(min_std), None

    def fit(self, data):
        frames = np.asarray(data.obs[data.mask], np.float64)
        self.mean, self.std = frames.mean(0), np.maximum(frames.std(0), self.min_std)
        self._dim = frames.shape[1]
        return self

    def transform(self, obs):
        obs = np.asarray(obs, np.float64)
        self._need(obs.shape[-1])
        return ((obs - self.mean) / self.std).astype(np.float32)

    def state(self):
        return {"min_std": self.min_std, "mean": self.mean.tolist(), "std": self.std.tolist()}


class GraspRelative(Normaliser):
    """The paper's relative-to-grasp scaling, generalised to any width and sensor.

    Args:
        grasp_frames: frames averaged into the grasp frame ``g`` (causally, see the module).
        quantile: ``scale`` is this quantile of ``|o_t - g|`` per channel over training frames.
        within: the scaled quantile lands at this value (1: most frames in [-1, 1]).
        min_scale: floor on the scale (raw units), for channels that barely move.
        clip: clip the result to ``[-clip, clip]`` (None = no clipping; the simulator clips at 1).
    """

    kind = "grasp"

    def __init__(
        self,
        grasp_frames: int = 1,
        quantile: float = 0.99,
        within: float = 1.0,
        min_scale: float = 1e-6,
        clip: float | None = None,
    ):
        if int(grasp_frames) < 1 or not 0 < quantile <= 1 or within <= 0:
            raise ValueError(
                f"GraspRelative: need grasp_frames >= 1, 0 < quantile <= 1 and within > 0, got "
                f"{grasp_frames}, {quantile}, {within}"
            )
        self.grasp_frames, self.quantile, self.within = int(grasp_frames), float(quantile), float(within)
        self.min_scale, self.clip, self._dim = float(min_scale), clip, None

    def _relative(self, obs: np.ndarray) -> np.ndarray:
        """``o_t - g_t`` with ``g_t`` the mean of frames ``0 .. min(t, k - 1)``."""
        k = min(self.grasp_frames, obs.shape[-2])
        head = np.cumsum(obs[..., :k, :], axis=-2) / np.arange(1, k + 1)[:, None]
        g = np.concatenate([head, np.repeat(head[..., -1:, :], obs.shape[-2] - k, axis=-2)], axis=-2)
        return obs - g

    def fit(self, data):
        rel = self._relative(np.asarray(data.obs, np.float64))[data.mask]
        self.scale = np.maximum(np.quantile(np.abs(rel), self.quantile, axis=0), self.min_scale) / self.within
        self._dim = rel.shape[1]
        return self

    def transform(self, obs):
        obs = np.asarray(obs, np.float64)
        self._need(obs.shape[-1])
        out = self._relative(obs) / self.scale
        return (out if self.clip is None else np.clip(out, -self.clip, self.clip)).astype(np.float32)

    def state(self):
        return {
            "grasp_frames": self.grasp_frames,
            "quantile": self.quantile,
            "within": self.within,
            "min_scale": self.min_scale,
            "clip": self.clip,
            "scale": self.scale.tolist(),
        }


NORMALISERS = {"zscore": ZScore, "grasp": GraspRelative}
"""Normaliser classes by `kind` (the CLI's ``--normalise`` names)."""


def load_normaliser(path: str | os.PathLike) -> Normaliser:
    """Read a normaliser written by `Normaliser.save`.

    Raises:
        ValueError: one line naming the file and field: not JSON, another format, a bad field.
    """
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a readable normaliser ({e})") from None
    if not isinstance(d, dict) or d.get("format") != FORMAT or d.get("kind") not in NORMALISERS:
        raise ValueError(
            f"{path}: field 'format'/'kind': not a haptic_click normaliser (kinds: {', '.join(NORMALISERS)})"
        )
    arrays = ("mean", "std") if d["kind"] == "zscore" else ("scale",)
    settings = {k: v for k, v in d.items() if k not in ("format", "kind", *arrays)}
    try:
        norm = NORMALISERS[d["kind"]](**settings)
        values = [np.asarray(d[k], np.float64) for k in arrays]
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: bad normaliser field ({e})") from None
    for k, v in zip(arrays, values):
        if v.ndim != 1 or v.size != values[0].size or not np.isfinite(v).all():
            raise ValueError(f"{path}: field '{k}': expected a finite list of {values[0].size} numbers")
        setattr(norm, k, v)
    norm._dim = values[0].size
    return norm
