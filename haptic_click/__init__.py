"""haptic_click: learning to represent haptic feedback for partially-observable tasks.

A teaching reimplementation of Sung, Salisbury & Saxena (ICRA 2017): a
detent-knob tactile simulator (`haptic_click.sim`), the deep variational
POMDP and its baselines (`haptic_click.models`), ELBO training, offline deep
Q-learning in the latent space (Algorithm 1), closed-loop evaluation and the
paper's tables (`haptic-click reproduce`).
"""
from . import evaluate, sim
from .data import DatasetError, HapticDataset
from .models import HapticPOMDP, LSTMPredictor, NonRecurrent, ChancePredictor
from .policy import LatentQPolicy, ThresholdPolicy
from .qlearn import QConfig, QNetwork, train_q
from .standard import load_standard
from .train import ELBOConfig, load_checkpoint, save_checkpoint, train_elbo

__version__ = "0.1.0"
__all__ = ["ChancePredictor", "DatasetError", "ELBOConfig", "HapticDataset", "HapticPOMDP",
           "LSTMPredictor", "LatentQPolicy", "NonRecurrent", "QConfig", "QNetwork", "ThresholdPolicy",
           "evaluate", "load_checkpoint", "load_standard", "save_checkpoint", "sim", "train_elbo",
           "train_q", "__version__"]
