"""The compiled simulator core (numba): one control step in two calls, and its parts.

`BatchSim` runs either this kernel (the default) or the numpy reference it
was written from (`KnobDynamics.advance_numpy`, `Tactile.forces`,
`SensorChain.read`, the label logic of `BatchSim.step`); choose with
`kernel="numba"|"numpy"` or the `HAPTIC_CLICK_KERNEL` environment variable.

A control step is `step_physics` (the phase, the 50 substeps at 1 kHz, the
contact state at the sensor's sample instant, the sample clock), then
numpy's tanh of the cover blur's arguments and exp of the creep decay's,
then `step_sense` (the cell forces, the sensor chain, the normalisation,
the expert labels and the episode records), over per-episode tables the
callers allocate once (`FLAG_KEYS`, `INT_KEYS`, `TIME_KEYS` and the
matrices of the parts); `read_sensors` is the sensor chain alone (the reads
of the grasp and hold at reset). The kernels repeat the reference's floating-point
operations in the reference's order, so the episodes (frames, labels,
truth) are the numpy result bit for bit. The two transcendental functions
where numpy's SIMD loops and the C library differ in the last bit stay in
numpy: the tanh of the cover blur `fingertip._phi` (only the 8 arguments per
finger that move with the contact line change from step to step; the
weights along the pad are fixed by the grasp, `fingertip.pad_weights` at
reset) and the creep decay `1 - exp(-dt / tau)`. The
sensor noise is drawn in the kernels from each episode's PCG64 generator
state by numpy's algorithm (`pcg64.py`: the same draws bit for bit, in about
a fifth of numpy's time), so the seeds' streams do not depend on the kernel; every
other draw stays in numpy. Finished episodes are not
advanced by the compiled step (their state is no longer observable: the
reference repeats their last frame and truth).

The two halves live in `kernel_physics.py` and `kernel_sense.py`, the
tables' columns in `columns.py` (all importable from here). The functions
are compiled on first use and cached on disk (`cache=True`, next to their
files in `__pycache__`; numba falls back to a per-user cache directory when
that is not writable). numba checks a cached function against its own file only, and
the kernels call helpers in other files: importing this module empties the cache when any
source file of `sim` has changed since it was built (`kernel_cache.refresh_kernels`).
The substep loop is written out once, in `kernel_physics._substeps` (a call
per substep costs several times the substep); the per-episode helpers are
called once per step.
"""

from __future__ import annotations

import os

from .columns import *  # noqa: F401,F403  (the tables' columns, as before the split)
from .columns import __all__ as _COLUMNS
from .kernel_physics import advance, step_physics
from .kernel_sense import read_sensors, step_sense
from .kernel_cache import refresh_kernels

refresh_kernels()  # numba's cache built from other sources than these is emptied (`kernel_cache`)

KERNELS = ("numba", "numpy")
ENV_VAR = "HAPTIC_CLICK_KERNEL"


def resolve_kernel(kernel: str | None = None) -> str:
    """The kernel to use: `kernel` if given, else `$HAPTIC_CLICK_KERNEL`, else "numba".

    Raises:
        ValueError: for any other name.
    """
    name = kernel if kernel is not None else os.environ.get(ENV_VAR, "numba")
    if name not in KERNELS:
        source = "kernel" if kernel is not None else f"${ENV_VAR}"
        raise ValueError(f"{source} must be 'numba' or 'numpy', got {name!r}")
    return name


__all__ = ["KERNELS", "ENV_VAR", "resolve_kernel", "advance", "step_physics", "step_sense", "read_sensors", *_COLUMNS]
