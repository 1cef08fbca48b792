"""haptic_click: learning to represent haptic feedback for partially-observable tasks.

A teaching reimplementation of Sung, Salisbury & Saxena (ICRA 2017): a
detent-knob tactile simulator (`haptic_click.sim`), the deep variational
POMDP and its baselines (`haptic_click.models`), ELBO training, offline deep
Q-learning in the latent space, closed-loop evaluation and the paper's tables.
"""
from . import sim
from .data import DatasetError, HapticDataset
from .standard import load_standard

__version__ = "0.1.0"
__all__ = ["DatasetError", "HapticDataset", "load_standard", "sim", "__version__"]
