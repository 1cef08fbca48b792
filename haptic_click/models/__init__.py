"""State-space models of haptic sequences: the paper's deep POMDP and its baselines.

Every model is a `Representation` (``loss``, ``features``, ``step``,
``predict``, ``filter``), so training, evaluation and Q-learning take any of them.
"""

from .base import LossOptions, OnlineFilter, Representation
from .baselines import LSTMPredictor, NonRecurrent
from .chance import ChancePredictor, LastFramePredictor
from .generative import ObservationModel, RewardModel, TransitionModel
from .latent_gaussian import LatentGaussianModel
from .memory import PriorMemory
from .elbo import sequence_elbo
from .pomdp import HapticPOMDP, POMDPFilter
from .recognition import RecognitionNet

#: The one registry of model classes, by CLI / results-key name.
MODELS = {
    "ours": HapticPOMDP,
    "lstm": LSTMPredictor,
    "non_recurrent": NonRecurrent,
    "chance": ChancePredictor,
    "last_frame": LastFramePredictor,
}


def model_class(class_name: str) -> type[Representation]:
    """The registered class called `class_name` (what a checkpoint names).

    Raises:
        KeyError: no registered class has that name.
    """
    for cls in MODELS.values():
        if cls.__name__ == class_name:
            return cls
    raise KeyError(class_name)


__all__ = [
    "MODELS",
    "model_class",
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
    "PriorMemory",
    "RecognitionNet",
    "Representation",
    "RewardModel",
    "TransitionModel",
    "sequence_elbo",
]
