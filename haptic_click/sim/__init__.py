"""The procedural detent-knob tactile simulator (numpy, with a compiled numba core).

`KNOBS` holds the paper's three knobs; `BatchSim` steps many episodes at once
(the numba kernel of `kernel.py` by default, the numpy reference with
`kernel="numpy"` or `HAPTIC_CLICK_KERNEL=numpy`); `KnobEnv` is the Gymnasium
view of one episode, `KnobVectorEnv` of N episodes (a `BatchSim` with
next-step autoreset, `gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")`); `ChanceController` is the
paper's chance baseline and data-collection controller; `collect_arrays` records
episodes with it as numpy arrays (`haptic_click.data.collect` wraps them in a
`HapticDataset`: the simulator imports nothing above it). `NominalPlan` (a blind timer) and `ClickOracle` (reads
the simulator's click) bound the task from below and above;
`calibration_table` measures both beside chance.
"""

import gymnasium as _gym

from .batch import TRUTH_STEP_KEYS, BatchSim
from .episodes import collect_arrays, rollout
from .calibration import calibration_table, timer_sweep
from .controller import ChanceController, ClickOracle, NominalPlan
from .env import KnobEnv
from .fingertip import LAYOUT, N_TAXELS, FingertipLayout
from .knobs import KNOB_NAMES, KNOBS, KnobSpec, get_knob, switch_torque, wells_torque
from .physics import FAILURES, PHASES
from .seeding import episode_seeds
from .vector import KnobVectorEnv

ENV_IDS = {name: f"haptic_click/{name.capitalize()}-v0" for name in KNOBS}
"""Registered Gymnasium ids, e.g. `haptic_click/Stirrer-v0`."""

for _name, _id in ENV_IDS.items():
    if _id not in _gym.registry:
        _gym.register(
            id=_id,
            entry_point="haptic_click.sim.env:KnobEnv",
            vector_entry_point="haptic_click.sim.vector:KnobVectorEnv",
            kwargs={"knob": _name},
        )

__all__ = [
    "BatchSim",
    "ChanceController",
    "ClickOracle",
    "ENV_IDS",
    "FAILURES",
    "FingertipLayout",
    "KNOB_NAMES",
    "KNOBS",
    "KnobEnv",
    "KnobSpec",
    "KnobVectorEnv",
    "LAYOUT",
    "N_TAXELS",
    "NominalPlan",
    "PHASES",
    "TRUTH_STEP_KEYS",
    "calibration_table",
    "collect_arrays",
    "episode_seeds",
    "get_knob",
    "rollout",
    "switch_torque",
    "timer_sweep",
    "wells_torque",
]


def __getattr__(name: str):  # `collect` moved to the data layer (one release)
    from .._moved import moved_attribute

    return moved_attribute(__name__, name)
