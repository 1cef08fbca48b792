"""The data layer: tactile episodes as `HapticDataset`, their files, the standard sets and batches.

* `dataset.py`: `HapticDataset` (padded episodes, phases, expert labels, ground truth);
  `check.py`: its validation (`DatasetError`); `npzfile.py`: the ``.npz`` format;
* `collection.py`: `collect`, the chance controller's episodes from the simulator;
* `standard.py`: the standard sets (`load_standard`, `dataset_for_seed`); `datasheet.py`: their README;
* `recordings.py`: your own recordings (CSV/NPZ); `normalise.py`: observation normalisers;
* `batches.py`: minibatches for torch (`iterate_batches`, `batch_mask`).

Importing it needs numpy only; torch loads with the first batch.
"""

from __future__ import annotations

from .batches import batch_mask, iterate_batches
from .check import DatasetError
from .collection import collect
from .dataset import SCHEMA_VERSION, HapticDataset
from .standard import dataset_for_seed, load_standard

__all__ = [
    "DatasetError",
    "HapticDataset",
    "SCHEMA_VERSION",
    "batch_mask",
    "collect",
    "dataset_for_seed",
    "iterate_batches",
    "load_standard",
]
