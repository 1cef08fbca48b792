"""The calibration table of a standard dataset's datasheet: does the task need touch?"""

from __future__ import annotations

from ..control.closed_loop import closed_loop
from ..control.policy import ThresholdPolicy
from ..data.dataset import HapticDataset
from ..data.standard import CALIBRATION_EPISODES
from ..sim.calibration import calibration_table


def calibrate_standard(
    datasets: dict[str, HapticDataset], n_episodes: int = CALIBRATION_EPISODES, seed: int = 0
) -> dict[str, dict]:
    """The datasheet's calibration: blind timer, click oracle, chance and the threshold detector.

    Args:
        datasets: knob -> the standard dataset of that knob (the threshold detector is tuned on it).
        n_episodes: fresh evaluation-stream episodes per knob.
        seed: seed of the evaluation stream.

    Returns:
        knob -> `sim.calibration_table` result with a `threshold` row added.
    """
    calibration = {}
    for knob, ds in datasets.items():
        calibration[knob] = calibration_table(knob, n_episodes=n_episodes, seed=seed)
        r = closed_loop(ThresholdPolicy.fit(ds), knob, n_episodes, seed=seed)
        calibration[knob]["threshold"] = {k: r[k] for k in ("rate", "ci95", "episodes", "failures")}
    return calibration
