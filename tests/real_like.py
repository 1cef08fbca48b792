"""Synthetic tactile recordings with the statistics of a real gripper array (not the knob simulator).

No real tactile set can ship with the package, so the user-path tests train on this:
``D`` channels (48 = a 4x4x3 array, or 96), ~60 recordings of a grasp-lift-place motion at
~10 Hz, three motion phases (or continuous actions: the gripper's velocity), and what real
readings show and the simulator does not:

* steps: contact starts and ends with a jump of every loaded channel;
* plateaus: the sensor updates every 2-4 control steps and holds its value in between;
* per-channel scales that differ 10x (gains log-uniform over a decade), a baseline offset
  per channel, slow drift (creep under load) and white noise, rounded to integer counts.

`real_like` returns raw counts as a `HapticDataset` built with `HapticDataset.from_arrays`
(the documented user path); normalise them on the training split before training.
"""

from __future__ import annotations

import numpy as np

from haptic_click.data import HapticDataset

PHASES = ("grasp", "move", "place")


def real_like(
    n_sequences: int = 60, channels: int = 48, continuous: bool = False, seed: int = 0, counts_per_unit: float = 40.0
) -> HapticDataset:
    """Recordings of grasping, moving and placing boxes, as a raw-count `HapticDataset`.

    Args:
        n_sequences: number of recordings.
        channels: ``D`` (48 or 96; any multiple of 3 works: x, y, z per taxel).
        continuous: actions are the gripper's ``[lift velocity, lateral velocity]`` per step
            (``A = 2``, float); False: the three phases 0/1/2.
        seed: one seed for everything.
        counts_per_unit: raw counts per unit of load (sets the raw scale).

    Returns:
        A padded dataset of ``n_sequences`` ragged recordings (lengths 35-55 steps).

    Raises:
        ValueError: ``channels`` not a positive multiple of 3, or ``n_sequences < 1``.
    """
    if channels < 3 or channels % 3 or n_sequences < 1:
        raise ValueError(
            f"channels must be a positive multiple of 3 and n_sequences >= 1, got {channels}, {n_sequences}"
        )
    rng = np.random.default_rng(seed)
    taxels = channels // 3
    gain = 10.0 ** rng.uniform(0.0, 1.0, channels)  # one decade of per-channel sensitivity
    offset = rng.uniform(-200.0, 200.0, channels)
    # how each taxel's three axes respond to normal load and to the two shear directions
    normal = np.abs(rng.normal(1.0, 0.3, taxels))
    shear = rng.normal(0.0, 0.5, (2, taxels))
    obs, actions = [], []
    for _ in range(n_sequences):
        t_grasp, t_move, t_place = (int(rng.integers(4, 9)), int(rng.integers(20, 30)), int(rng.integers(8, 16)))
        length = t_grasp + t_move + t_place
        phase = np.repeat([0, 1, 2], [t_grasp, t_move, t_place])
        mass = rng.uniform(0.5, 2.0)  # the box: sets the load and the shear while moving
        grip = rng.uniform(0.8, 1.2)
        contact_at = int(rng.integers(1, t_grasp))  # step: the fingers close on the box
        release_at = t_grasp + t_move + int(rng.integers(t_place // 2, t_place))
        lift = np.where(phase == 1, rng.uniform(0.5, 1.5), 0.0) * np.sin(np.linspace(0, np.pi, length)) ** 2
        lateral = np.where(phase == 1, rng.uniform(-1.0, 1.0), 0.0) * np.ones(length)
        load = np.zeros((length, channels))
        creep = 0.0
        for t in range(length):
            touching = contact_at <= t < release_at
            creep = creep + 0.02 * (1.0 - creep) if touching else 0.0
            n = grip * (1.0 + 0.3 * creep) * normal if touching else np.zeros(taxels)
            sx = mass * (lift[t] * shear[0] + 0.5 * lateral[t] * shear[1]) if touching else np.zeros(taxels)
            sy = mass * (lateral[t] * shear[0] - 0.5 * lift[t] * shear[1]) if touching else np.zeros(taxels)
            load[t] = np.stack([sx, sy, n], axis=1).reshape(-1)
        walk = np.cumsum(rng.normal(0.0, 0.3, (length, channels)), axis=0)
        reading = offset + gain * (counts_per_unit * load + walk + rng.normal(0.0, 1.5, (length, channels)))
        held = np.empty_like(reading)
        t, period = 0, int(rng.integers(2, 5))  # the sensor's own update period, in control steps
        while t < length:
            held[t : t + period] = reading[t]
            t += period
        obs.append(np.round(held).astype(np.float32))
        if continuous:
            actions.append(np.stack([lift, lateral], axis=1).astype(np.float32))
        else:
            actions.append(phase.astype(np.int64))
    return HapticDataset.from_arrays(
        obs,
        actions,
        n_actions=None if continuous else len(PHASES),
        meta={
            "source": "tests/real_like.py",
            "seed": int(seed),
            "channels": int(channels),
            "continuous": bool(continuous),
        },
    )
