"""The procedural detent-knob tactile simulator (numpy only).

`KNOBS` holds the paper's three knobs; `BatchSim` steps many episodes at once;
`KnobEnv` is the Gymnasium view of one episode; `ChanceController` is the
paper's chance baseline and data-collection controller; `collect` records a
`HapticDataset` with it. `NominalPlan` (a blind timer) and `ClickOracle` (reads
the simulator's click) bound the task from below and above;
`calibration_table` measures both beside chance.
"""
import gymnasium as _gym

from .batch import TRUTH_STEP_KEYS, BatchSim
from .collect import collect, rollout
from .calibration import calibration_table, timer_sweep
from .controller import ChanceController, ClickOracle, NominalPlan
from .env import KnobEnv
from .fingertip import LAYOUT, N_TAXELS, FingertipLayout
from .knobs import KNOBS, KnobSpec, get_knob, switch_torque, wells_torque
from .physics import FAILURES
from .seeding import episode_seeds

ENV_IDS = {name: f"haptic_click/{name.capitalize()}-v0" for name in KNOBS}
"""Registered Gymnasium ids, e.g. `haptic_click/Stirrer-v0`."""

for _name, _id in ENV_IDS.items():
    if _id not in _gym.registry:
        _gym.register(id=_id, entry_point="haptic_click.sim.env:KnobEnv", kwargs={"knob": _name})

__all__ = ["BatchSim", "ChanceController", "ClickOracle", "NominalPlan", "calibration_table", "timer_sweep", "ENV_IDS", "FAILURES", "FingertipLayout", "KNOBS",
           "KnobEnv", "KnobSpec", "LAYOUT", "N_TAXELS", "TRUTH_STEP_KEYS", "collect",
           "episode_seeds", "get_knob", "rollout", "switch_torque", "wells_torque"]
