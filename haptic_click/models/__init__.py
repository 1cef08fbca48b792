"""State-space models of haptic sequences: the paper's deep POMDP and its baselines.

Every model is a `Representation` (``loss``, ``features``, ``step``,
``predict``, ``filter``), so training, evaluation and Q-learning take any of them.
"""

from .base import LossOptions, OnlineFilter, Representation
from .baselines import LSTMPredictor, NonRecurrent
from .chance import ChancePredictor, LastFramePredictor
from .generative import ObservationModel, RewardModel, TransitionModel
from .latent_gaussian import LatentGaussianModel
from .pomdp import HapticPOMDP, POMDPFilter, sequence_elbo
from .recognition import RecognitionNet

#: CLI / results-key names of the model classes.
MODELS = {
    "ours": HapticPOMDP,
    "lstm": LSTMPredictor,
    "non_recurrent": NonRecurrent,
    "chance": ChancePredictor,
    "last_frame": LastFramePredictor,
}

__all__ = [
    "MODELS",
    "ChancePredictor",
    "HapticPOMDP",
    "LastFramePredictor",
    "LatentGaussianModel",
    "LSTMPredictor",
    "LossOptions",
    "NonRecurrent",
    "ObservationModel",
    "OnlineFilter",
    "POMDPFilter",
    "RecognitionNet",
    "Representation",
    "RewardModel",
    "TransitionModel",
    "sequence_elbo",
]
