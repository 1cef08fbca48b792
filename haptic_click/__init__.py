"""haptic_click: learning to represent haptic feedback for partially-observable tasks.

A teaching reimplementation of Sung, Salisbury & Saxena (ICRA 2017). The
subpackages are the pipeline's layers, each importing only those before it:
the detent-knob tactile simulator (`sim`), datasets (`data`), the deep
variational POMDP, its baselines and the Q-networks (`models`), persistence
(`store`), ELBO training and offline deep Q-learning (`learn`), policies and
the closed loop (`control`), evaluation (`evaluate`), the paper's tables
(`reproduce`) and the command line (`cli`); the widgets (`haptic_click.widgets`)
sit on top.

Only the simulator (numpy) is imported with the package; the other names are
imported on first use (PEP 562), so ``import haptic_click`` and the
``haptic-click`` command start at once and torch loads only when needed.
"""

from __future__ import annotations

import importlib

from . import _moved, sim  # sim: numpy only; registers the Gymnasium ids (haptic_click/Stirrer-v0, ...)

_moved.install()  # the old module paths (haptic_click.qlearn, ...) import, with a DeprecationWarning

__version__ = "0.1.0"

_MODULES = {"data": "data", "evaluate": "evaluate", "latent": "evaluate.latent"}
"""Public module name -> its home."""

_EXPORTS = {
    "DatasetError": "data",
    "HapticDataset": "data",
    "collect": "data",
    "load_standard": "data",
    "HapticPOMDP": "models",
    "LSTMPredictor": "models",
    "NonRecurrent": "models",
    "ChancePredictor": "models",
    "QNetwork": "models.qnetwork",
    "ELBOConfig": "learn.train",
    "train_elbo": "learn.train",
    "QConfig": "learn.qlearn",
    "train_q": "learn.qlearn",
    "LatentQPolicy": "control.policy",
    "ThresholdPolicy": "control.policy",
    "plan_hold_steps": "control.policy",
    "closed_loop": "control.closed_loop",
    "ChanceController": "sim",
    "CheckpointError": "store.checkpoint",
    "load_checkpoint": "store.checkpoint",
    "save_checkpoint": "store.checkpoint",
    "load_q": "store.checkpoint",
    "save_q": "store.checkpoint",
}
"""Public name -> the module of the package that holds it."""
__all__ = sorted(_EXPORTS) + sorted(_MODULES) + ["__version__", "sim"]


def __getattr__(name: str):
    if name in _MODULES:
        value = importlib.import_module(f".{_MODULES[name]}", __name__)
    elif name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    else:
        raise AttributeError(f"module 'haptic_click' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
