"""Shared test setup: one torch thread per test process.

The suite runs with `pytest -n 2` on 2 cores; small models run faster on one
thread, and two workers with two threads each would oversubscribe the CPU.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

torch.set_num_threads(1)
