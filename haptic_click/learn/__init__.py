"""Learning from recorded episodes: the representations' losses and the Q-functions.

* `train.py`: `train_elbo` with `ELBOConfig`, training of any `Representation` on its
  loss (the negative ELBO for `HapticPOMDP`, paper §III-C);
* `qlearn.py`: `train_q` with `QConfig`, offline deep Q-learning in the learned state
  (Algorithm 1); the networks themselves are in `haptic_click.models.qnetwork`.
"""

from __future__ import annotations

from .qlearn import QConfig, train_q
from .train import ELBOConfig, TrainingError, train_elbo

__all__ = ["ELBOConfig", "QConfig", "TrainingError", "train_elbo", "train_q"]
