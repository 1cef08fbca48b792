"""Control: the closed-loop policies and the closed loop that runs them on the simulator.

* `policy.py`: `LatentQPolicy` (greedy in a learned Q-function), `ThresholdPolicy` (a tuned
  click detector), `fit_timer` (the best blind plan), `QRecorder`; none reads the ground truth;
* `closed_loop.py`: `closed_loop(policy, knob, ...)`, success, failure reasons and stop timing on
  fresh evaluation episodes (scored by the simulator's ground truth).

The simulator's own controllers (chance, the blind plan, the click oracle) are in
`haptic_click.sim.controller`.
"""

from __future__ import annotations

from .closed_loop import closed_loop
from .policy import LatentQPolicy, QRecorder, ThresholdPolicy, fit_timer, plan_hold_steps

__all__ = ["LatentQPolicy", "QRecorder", "ThresholdPolicy", "closed_loop", "fit_timer", "plan_hold_steps"]
