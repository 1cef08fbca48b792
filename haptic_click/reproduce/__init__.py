"""`haptic-click reproduce`: every row of the paper's Tables I and II on all three knobs.

* `config.py`: `ReproduceConfig`, its full and quick presets;
* `pipeline.py`: the steps of one knob (`knob_data`, `build_models`,
  `train_models`, `fit_policies` with `blind_policies` and `fit_row`, `evaluate_rows`, together `run_knob`);
* `jobs.py`: the same steps as a graph of small tasks per (knob, seed);
* `run.py`: `reproduce` over knobs and seeds, the tasks run in parallel;
* `tables.py`: `aggregate` over seeds and `tables_markdown`, beside the paper's numbers (`PAPER`);
* `folders.py`: the layout of a reproduce folder (`checkpoint_dir`) and `load_policy` from it;
* `workers.py`: a task graph in parallel processes (`run_graph`).
"""

from __future__ import annotations

from .config import ReproduceConfig
from .folders import POLICIES, checkpoint_dir, load_policy
from .pipeline import (
    best_oracle,
    blind_policies,
    build_models,
    evaluate_rows,
    fit_policies,
    fit_row,
    knob_data,
    run_knob,
    train_models,
)
from .run import reproduce
from .tables import KNOBS, PAPER, PROBED, ROWS, aggregate, tables_markdown

__all__ = [
    "KNOBS",
    "PAPER",
    "POLICIES",
    "PROBED",
    "ROWS",
    "ReproduceConfig",
    "aggregate",
    "best_oracle",
    "blind_policies",
    "build_models",
    "checkpoint_dir",
    "evaluate_rows",
    "fit_policies",
    "fit_row",
    "knob_data",
    "load_policy",
    "reproduce",
    "run_knob",
    "tables_markdown",
    "train_models",
]
