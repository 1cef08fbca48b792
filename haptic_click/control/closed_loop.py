"""Closed-loop evaluation on the simulator: success, failure reasons, stop timing.

The paper's Table I (right) and Table II. Episodes come from the "evaluate"
seed stream, which never coincides with the data-collection stream, and run
as one batch: the batched simulator and one batched policy step for all
running episodes. The simulator's ground truth scores the episodes; the
policy never sees it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..sim.batch import BatchSim
from ..sim.episodes import rollout
from ..sim.knobs import KnobSpec, get_knob
from ..sim.physics import CONTROL_DT
from ..sim.seeding import episode_seeds
from ..sim.stats import success_summary


def closed_loop(
    policy,
    knob: str | KnobSpec,
    n_episodes: int = 200,
    seed: int = 0,
    batch_size: int = 500,
    keep_rollout: bool = False,
    stream: str = "evaluate",
) -> dict[str, Any]:
    """Run `policy` on `n_episodes` fresh episodes of `knob`.

    Args:
        policy: anything with `reset(n)` and `act(obs [n, 44]) -> [n]`.
        knob: knob name or spec.
        n_episodes: episodes to run (> 0).
        seed: seed of the evaluation stream (episodes `0..n_episodes-1`).
        batch_size: episodes simulated together.
        keep_rollout: also return the recorded episodes (frames, phases, truth).
        stream: seed purpose of the episodes: "evaluate" (what `reproduce` reports) or "tune"
            (development and ablations: choices are made there, never on "evaluate").

    Returns:
        dict: `rate`, `ci95` (Wilson), `episodes`, `successes`, `failures`
        (reason -> count), `timing` (`mean_s`, `std_s`, `n`: stop time minus
        click time on successes), per-episode `success`, `failure`,
        `stop_delay_s`, and `rollouts` (list of batch outputs) if asked.
    """
    spec = get_knob(knob)
    if not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes must be a positive integer, got {n_episodes!r}")
    outs = []
    for start in range(0, n_episodes, batch_size):
        stop = min(start + batch_size, n_episodes)
        sim = BatchSim(spec, episode_seeds(seed, stream, start, stop))
        outs.append(rollout(sim, policy))
    success = np.concatenate([o["success"] for o in outs])
    failure = np.concatenate([o["failure"] for o in outs])
    delay = np.concatenate([(o["stop_step"] - o["click_step"]) * CONTROL_DT for o in outs])
    delay = np.where(success, delay, np.nan)
    k = int(success.sum())
    d = delay[success]
    result = {
        **success_summary(success, failure),
        "timing": {"mean_s": float(d.mean()) if k else None, "std_s": float(d.std()) if k else None, "n": k},
        "success": success,
        "failure": failure,
        "stop_delay_s": delay,
    }
    if keep_rollout:
        result["rollouts"] = outs
    return result
