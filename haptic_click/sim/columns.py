"""The layout of the simulator's tables: the columns the numpy reference and the compiled step share.

`BatchSim` keeps each episode's state in rows of a few matrices (episodes on
axis 0); these name their columns. The compiled step (`kernel_physics`,
`kernel_sense`) reads them by index, the numpy classes by key.
"""

# columns of the substep parameter matrix (`physics.substep_params`)
SUBSTEP_KEYS = (
    "k_s",
    "slip_kinetic",
    "slip_limit",
    "wall",
    "wall_lo",
    "k_w",
    "b_w",
    "friction",
    "damping",
    "inv_j",
    "w2",
    "zw",
)
# columns of the mechanical state matrix (`KnobDynamics.state`)
STATE_KEYS = ("th", "om", "thg", "omg", "delta", "ring", "ring_v", "tc")


# columns of `BatchSim`'s per-episode tables, read and written by `step_physics` / `step_sense`
FLAG_KEYS = ("done", "clicked", "success", "terminated", "truncated")
INT_KEYS = ("phase", "step_index", "ep_t", "click_step", "stop_step", "stop_count", "code")
TIME_KEYS = ("phase_t0", "last_sample", "speed", "click_angle", "window_lo", "window_hi", "break")
# columns of the sensor tables: [B, 5, 44] (`SensorChain.S`) and [B, 5] (`SensorChain.Q`)
SENSOR_ROWS = ("gain_cpn", "offset", "play", "creep", "baseline")
SENSOR_SCALARS = ("noise", "drift", "creep", "hysteresis", "creep_tau")
DONE, CLICKED, SUCCESS, TERMINATED, TRUNCATED = range(5)
PHASE, STEP_INDEX, EP_T, CLICK_STEP, STOP_STEP, STOP_COUNT, CODE = range(7)
PHASE_T0, LAST_SAMPLE, SPEED, CLICK_ANGLE, WINDOW_LO, WINDOW_HI, BREAK = range(7)
# columns of the per-step scratch W [B, 11] handed from `step_physics` to `step_sense`
W_THG, W_RING, W_OMG, W_WALL, W_THMAX, W_TH0, W_SQRT_DT, W_SLIPPED, W_DECAY = range(9)
N_SCRATCH = 9
# failure codes: 1 + the index in `physics.FAILURES` (checked there)
SLIP, NEAR_BREAKING, WALL_PUSH, EXCESSIVE, SECOND_CLICK, STUCK, INSUFFICIENT, TIMEOUT = range(1, 9)
N_ZARGS = 8  # per finger, the blur arguments that move with the contact line: 3 + 3 column edges, 2 sides

# columns of the grasp matrix (`Tactile.G`)
GRASP_KEYS = (
    "direction",
    "normal0",
    "offset",
    "offset_angle",
    "k_grip",
    "vib_n",
    "vib_hz",
    "vib_phase",
    "shear",
    "z0_1",
    "z0_2",
    "x_a",
    "x_b",
    "tilt",
    "sigma",
    "axial",
)

__all__ = [
    "SUBSTEP_KEYS",
    "STATE_KEYS",
    "FLAG_KEYS",
    "INT_KEYS",
    "TIME_KEYS",
    "SENSOR_ROWS",
    "SENSOR_SCALARS",
    "DONE",
    "CLICKED",
    "SUCCESS",
    "TERMINATED",
    "TRUNCATED",
    "PHASE",
    "STEP_INDEX",
    "EP_T",
    "CLICK_STEP",
    "STOP_STEP",
    "STOP_COUNT",
    "CODE",
    "PHASE_T0",
    "LAST_SAMPLE",
    "SPEED",
    "CLICK_ANGLE",
    "WINDOW_LO",
    "WINDOW_HI",
    "BREAK",
    "W_THG",
    "W_RING",
    "W_OMG",
    "W_WALL",
    "W_THMAX",
    "W_TH0",
    "W_SQRT_DT",
    "W_SLIPPED",
    "N_SCRATCH",
    "SLIP",
    "NEAR_BREAKING",
    "WALL_PUSH",
    "EXCESSIVE",
    "SECOND_CLICK",
    "STUCK",
    "INSUFFICIENT",
    "TIMEOUT",
    "N_ZARGS",
    "GRASP_KEYS",
    "TRUTH_STEP_KEYS",
]
TRUTH_STEP_KEYS = ("knob_angle", "gripper_angle", "contact_torque", "click", "slip", "wall")
"""The per-step ground truth of `BatchSim.truth` (and `KnobEnv` infos): scoring only, never a policy input."""
