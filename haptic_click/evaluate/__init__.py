"""Evaluation (the paper's §IV): prediction error, closed-loop success and stop timing, the latent probes.

* prediction error (Table I, left): `prediction_error`, `prediction_errors` (`prediction.py`);
* closed-loop success (Table I, right) and stop timing (Table II): `closed_loop`, whose home is
  `haptic_click.control.closed_loop` (re-exported here: the evaluation's entry point);
* what the latent state knows: `haptic_click.evaluate.latent` (paths, projections, probes);
* the datasheet's calibration of a standard dataset: `calibrate_standard` (`calibration.py`);
* confidence intervals: `wilson_interval`, `success_summary` (home: `haptic_click.sim.stats`).
"""

from __future__ import annotations

from ..control.closed_loop import closed_loop
from ..sim.stats import success_summary, wilson_interval
from .calibration import calibrate_standard
from .prediction import prediction_error, prediction_errors

__all__ = [
    "calibrate_standard",
    "closed_loop",
    "prediction_error",
    "prediction_errors",
    "success_summary",
    "wilson_interval",
]
