"""Datasets from the simulator: the chance controller's episodes, recorded as the paper did."""

from __future__ import annotations

from ..sim.episodes import collect_arrays
from ..sim.knobs import KnobSpec
from .dataset import HapticDataset


def collect(
    knob: str | KnobSpec,
    n_success: int,
    n_failure: int,
    seed: int = 0,
    batch_size: int = 256,
    max_episodes: int = 20000,
    progress: bool = True,
) -> HapticDataset:
    """Collect a dataset with the chance controller (the paper's procedure).

    Episodes run in batches; every episode (its physics and its plan) draws
    from its own seed, and the first `n_success` successes and the first
    `n_failure` failures in episode order are kept, so the result does not
    depend on `batch_size`. After the first batch, each is sized to what is
    still missing at the outcome rates seen so far (`sim.episodes.next_batch`),
    so few episodes run past the last one kept (``meta["episodes_run"]``).

    Args:
        knob: knob name or spec.
        n_success: successful episodes to keep.
        n_failure: failed episodes to keep.
        seed: the one seed of the dataset.
        batch_size: episodes simulated together.
        max_episodes: give up after this many episodes (RuntimeError).
        progress: show a tqdm bar.

    Returns:
        `HapticDataset` with ground truth (`truth`) and metadata (`meta`); the arrays are
        those of `haptic_click.sim.episodes.collect_arrays`.
    """
    return HapticDataset(
        **collect_arrays(
            knob, n_success, n_failure, seed=seed, batch_size=batch_size, max_episodes=max_episodes, progress=progress
        )
    )
