"""HapticDataset: padded tactile episodes, phases, expert labels and ground truth.

Row ``t`` of an episode follows the package's time convention (the docs' "Time conventions" page):
phase ``a_t`` was executed for 50 ms, then ``o_t`` was read and ``r_t`` is the expert label; row 0
is the reset frame with ``a_0 = 0``. Episodes are padded to a common length ``T`` and only the first
``lengths[i]`` rows of episode ``i`` are data: use `mask` (or a batch's ``"mask"``), never the
padding. Padding is never "fixed" (nothing is zeroed, truncated or clipped behind your back), but it
must still hold *valid* values (finite observations, actions in range, rewards in {-1, 0, 1}) so that
a model that embeds padded actions cannot crash; `from_arrays` pads with zeros.

File format: ``.npz`` without pickle, schema version :data:`SCHEMA_VERSION` (see `npzfile.py`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .check import (  # noqa: F401  (DatasetError is re-exported: its home for users)
    DatasetError,
    _err,
    check_fields,
    guess_n_actions,
    pad_ragged,
)
from .npzfile import SCHEMA_VERSION, read_dataset, write_dataset  # noqa: F401  (SCHEMA_VERSION: re-exported)
from .batches import dataset_batch, length_grouped
from .splits import concat_fields, split_indices

if TYPE_CHECKING:  # torch loads only when batches are asked for: the simulator needs numpy alone
    import torch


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

    def __init__(
        self, obs, actions, rewards, lengths, success, truth=None, meta=None, n_actions=3, *, source: str = "<arrays>"
    ):
        fields = check_fields(str(source), obs, actions, rewards, lengths, success, truth, meta, n_actions)
        self.obs, self.actions, self.n_actions = fields["obs"], fields["actions"], fields["n_actions"]
        self.rewards, self.lengths, self.success = fields["rewards"], fields["lengths"], fields["success"]
        self.truth, self.meta = fields["truth"], fields["meta"]

    @classmethod
    def from_arrays(
        cls, obs, actions, rewards=None, success=None, truth=None, meta=None, n_actions=None, *, lengths=None
    ) -> HapticDataset:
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
            obs, actions, rewards, truth, lengths = pad_ragged(src, obs, actions, rewards, truth)
        obs = np.asarray(obs)
        if obs.ndim != 3:
            raise _err(src, "obs", f"expected shape [N, T, D], got {list(obs.shape)}")
        N, T = obs.shape[:2]
        lengths = np.full(N, T, np.int64) if lengths is None else lengths
        rewards = np.zeros((N, T), np.int8) if rewards is None else rewards
        success = np.zeros(N, bool) if success is None else success
        if n_actions is None:
            n_actions = guess_n_actions(actions)
        return cls(obs, actions, rewards, lengths, success, truth, meta, n_actions)

    @classmethod
    def from_csv(
        cls, path: str | os.PathLike, obs: str | Sequence[str], actions: str | Sequence[str], **options: Any
    ) -> HapticDataset:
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
        return write_dataset(self, path, overwrite)

    @classmethod
    def load(cls, path: str | os.PathLike) -> HapticDataset:
        """Read and validate a dataset written by `save` (``allow_pickle=False``).

        Raises:
            FileNotFoundError: no such file.
            DatasetError: not an ``.npz``, corrupted, unknown schema version, or bad content.
        """
        return cls(**read_dataset(path))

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
        return HapticDataset(
            self.obs[sel],
            self.actions[sel],
            self.rewards[sel],
            self.lengths[sel],
            self.success[sel],
            {k: v[sel] for k, v in self.truth.items()},
            self.meta,
            self.n_actions,
        )

    __getitem__ = subset

    def with_obs(self, obs) -> HapticDataset:
        """The same episodes with other observations (e.g. normalised): ``[N, T, D']``, any ``D'``.

        Everything else (actions, rewards, lengths, success, truth, meta) is kept; the result is
        validated like any dataset (padding included).
        """
        return HapticDataset(
            obs, self.actions, self.rewards, self.lengths, self.success, self.truth, self.meta, self.n_actions
        )

    def split(
        self, val_fraction: float = 0.2, seed: int | np.random.Generator | None = 0, by: str | None = None
    ) -> tuple[HapticDataset, HapticDataset]:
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
        train, val = split_indices(self, val_fraction, seed, by)
        return self.subset(train), self.subset(val)

    @classmethod
    def concat(cls, datasets: Sequence[HapticDataset]) -> HapticDataset:
        """Join datasets of equal ``obs_dim``, ``n_actions`` and truth names; pad to the max ``T``.

        ``meta`` is kept if all are equal, else it becomes ``{"parts": [meta, ...]}``.
        """
        return cls(**concat_fields(datasets))

    # --------------------------------------------------------------------------- batches
    def to_batch(self, idx=None) -> dict[str, torch.Tensor]:
        """Episodes ``idx`` (default all) as torch tensors, trimmed to their longest length.

        Returns:
            ``{"obs": float32 [B, L, D], "actions": int64 [B, L] (or float32 [B, L, A]),
            "rewards": int64 [B, L],
            "mask": bool [B, L], "lengths": int64 [B]}`` with ``L = max(lengths)``; the
            tensors own fresh memory (changing them never changes the dataset).
        """
        return dataset_batch(self, self._index(idx))

    def batches(
        self,
        batch_size: int,
        shuffle: bool = True,
        seed: int | np.random.Generator | None = None,
        drop_last: bool = False,
        length_groups: int = 1,
    ) -> Iterator[dict[str, torch.Tensor]]:
        """One pass of minibatches (dicts as in `to_batch`) over all episodes.

        Args:
            batch_size: episodes per batch (the last may be smaller unless ``drop_last``).
            shuffle: permute with ``numpy.random.default_rng(seed)``: an int seed gives the
                same order every time, a Generator a new order on every call.
            seed: int, ``numpy.random.Generator`` or None (fresh entropy).
            drop_last: skip a last, smaller batch.
            length_groups: with `shuffle`, the episodes of every this many batches are sorted by
                length before they are cut (`haptic_click.data.batches.length_grouped`: less
                padding), and the batches are then shuffled; 1 = off. Needs an int `seed`.
        """
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if length_groups < 1:
            raise ValueError(f"length_groups must be >= 1, got {length_groups}")
        if length_groups > 1 and shuffle and not isinstance(seed, (int, np.integer)):
            raise ValueError("length_groups > 1 needs an int seed (it also orders the batches)")
        n = len(self)
        order = np.random.default_rng(seed).permutation(n) if shuffle else np.arange(n)
        stop = n - n % batch_size if drop_last else n
        groups = length_groups if shuffle else 1
        sels = length_grouped(order[:stop], self.lengths, batch_size, groups, seed)  # seed read only if groups > 1
        return (self.to_batch(sel) for sel in sels)

    def summary(self) -> dict[str, Any]:
        """Counts and sizes: episodes, successes, lengths, dimensions, truth names, meta."""
        return {
            "episodes": len(self),
            "successes": int(self.success.sum()),
            "failures": int((~self.success).sum()),
            "mean_length": float(self.lengths.mean()),
            "min_length": int(self.lengths.min()),
            "max_length": int(self.lengths.max()),
            "padded_length": self.padded_length,
            "obs_dim": self.obs_dim,
            "actions": self.action_kind,
            "n_actions": self.n_actions,
            "truth": sorted(self.truth),
            "meta": self.meta,
        }

    def __repr__(self) -> str:
        return f"HapticDataset({', '.join(f'{k}={v!r}' for k, v in self.summary().items())})"
