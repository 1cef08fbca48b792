"""haptic_click: learning to represent haptic feedback for partially-observable tasks.

A teaching reimplementation of Sung, Salisbury & Saxena (ICRA 2017): a
detent-knob tactile simulator (`haptic_click.sim`), the deep variational
POMDP and its baselines (`haptic_click.models`), ELBO training, offline deep
Q-learning in the latent space (Algorithm 1), closed-loop evaluation and the
paper's tables (`haptic-click reproduce`).

Only the simulator (numpy) is imported with the package; the other names are
imported on first use (PEP 562), so ``import haptic_click`` and the
``haptic-click`` command start at once and torch loads only when needed.
"""
from __future__ import annotations

import importlib

from . import sim  # numpy only; registers the Gymnasium ids (haptic_click/Stirrer-v0, ...)

__version__ = "0.1.0"

_EXPORTS = {
    "evaluate": None, "latent": None,
    "DatasetError": "data", "HapticDataset": "data",
    "HapticPOMDP": "models", "LSTMPredictor": "models", "NonRecurrent": "models", "ChancePredictor": "models",
    "LatentQPolicy": "policy", "ThresholdPolicy": "policy",
    "QConfig": "qlearn", "QNetwork": "qlearn", "train_q": "qlearn",
    "load_standard": "standard",
    "ELBOConfig": "train", "train_elbo": "train",
    "CheckpointError": "checkpoint", "load_checkpoint": "checkpoint", "save_checkpoint": "checkpoint",
    "load_q": "checkpoint", "save_q": "checkpoint",
}
__all__ = sorted(_EXPORTS) + ["__version__", "sim"]


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'haptic_click' has no attribute {name!r}")
    where = _EXPORTS[name]
    value = importlib.import_module(f".{where or name}", __name__)
    if where is not None:
        value = getattr(value, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
