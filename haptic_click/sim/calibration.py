"""How hard a knob is without touch: the blind timer, the click oracle and chance.

Three numbers say whether a task needs touch, all measured on fresh
evaluation-stream episodes:

* the **best blind timer**: the best fixed plan (hold h steps, rotate r steps,
  stop) over a grid of plans: what a stopwatch achieves;
* the **click oracle**: stop k steps after the simulator's click (it reads the
  ground truth): what a perfect touch policy achieves;
* the **chance controller** (the paper's data-collection controller).

A task where the timer wins needs no touch; a task where the oracle fails
cannot be won by touch. `calibration_table` measures all three for a knob.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .stats import success_summary
from .batch import BatchSim
from .episodes import start
from .controller import ChanceController, ClickOracle, NominalPlan
from .knobs import KnobSpec, get_knob
from .seeding import episode_seeds

TIMER_HOLDS = (5, 9, 13)
"""Hold durations (control steps) of the blind-timer sweep."""
TIMER_ROTATES = tuple(range(2, 81))
"""Rotation durations (control steps) of the blind-timer sweep."""
ORACLE_DELAYS = (0, 1, 2, 3)
"""Steps between the click and the oracle's stop."""


def outcomes(sim: BatchSim, policy) -> dict[str, np.ndarray]:
    """Run every episode of `sim` to its end and keep only the per-episode results.

    The light sibling of `collect.rollout` (no frames are kept), for sweeps
    over many plans.

    Returns:
        dict of [B] arrays: success, failure (str, "" for success), click_step, stop_step.
    """
    obs = start(sim, policy)
    while not sim.done.all():
        a = np.where(~sim.done, policy.act(obs), 0)
        obs, _, _, _ = sim.step(a)
    return {
        "success": sim.success.copy(),
        "failure": np.array([f or "" for f in sim.failure]),
        "click_step": sim.click_step.copy(),
        "stop_step": sim.stop_step.copy(),
    }


def timer_sweep(
    knob: str | KnobSpec,
    seeds: Sequence,
    holds: Sequence[int] = TIMER_HOLDS,
    rotates: Sequence[int] = TIMER_ROTATES,
    chunk: int = 8192,
) -> np.ndarray:
    """Success rate of every fixed plan (hold h, rotate r, stop) on the same episodes.

    Args:
        knob: knob name or spec.
        seeds: episode seeds (each plan runs on every one of them).
        holds: hold durations to try.
        rotates: rotation durations to try.
        chunk: episodes simulated together.

    Returns:
        [len(holds), len(rotates)] success rates.
    """
    spec = get_knob(knob)
    seeds = list(seeds)
    plans = [(h, r) for h in holds for r in rotates]
    jobs = [(i, s) for i in range(len(plans)) for s in range(len(seeds))]
    wins = np.zeros(len(plans))
    for lo in range(0, len(jobs), chunk):
        part = jobs[lo : lo + chunk]
        plan = np.array([plans[i] for i, _ in part])
        out = outcomes(BatchSim(spec, [seeds[s] for _, s in part]), NominalPlan(plan[:, 0], plan[:, 1]))
        np.add.at(wins, [i for i, _ in part], out["success"])
    return (wins / len(seeds)).reshape(len(holds), len(rotates))


def best_timer(
    rates: np.ndarray, holds: Sequence[int] = TIMER_HOLDS, rotates: Sequence[int] = TIMER_ROTATES
) -> tuple[int, int]:
    """The (hold, rotate) plan with the highest rate in a `timer_sweep` result (first on ties)."""
    i, j = np.unravel_index(int(np.argmax(rates)), rates.shape)
    return int(holds[i]), int(rotates[j])


def calibration_table(
    knob: str | KnobSpec,
    n_episodes: int = 400,
    seed: int = 0,
    holds: Sequence[int] = TIMER_HOLDS,
    rotates: Sequence[int] = TIMER_ROTATES,
) -> dict:
    """The blind timer, the click oracle and chance on `n_episodes` fresh episodes of `knob`.

    The timer's plan is chosen on these same episodes (an optimistic figure
    for the timer); every row uses the evaluation seed stream.

    Returns:
        dict with `timer` (summary + `plan`), `oracle` (summary + `k`, and
        `by_k`: rate per delay), `chance` (summary).
    """
    spec = get_knob(knob)
    seeds = episode_seeds(seed, "evaluate", 0, n_episodes)
    rates = timer_sweep(spec, seeds, holds, rotates)
    plan = best_timer(rates, holds, rotates)
    timer = outcomes(BatchSim(spec, seeds), NominalPlan(*plan))
    by_k = {}
    for k in ORACLE_DELAYS:
        by_k[k] = outcomes(BatchSim(spec, seeds), ClickOracle(k, hold=plan[0]))
    best_k = max(ORACLE_DELAYS, key=lambda k: by_k[k]["success"].mean())
    chance = outcomes(BatchSim(spec, seeds), ChanceController(spec, episode_seeds(seed, "controller", 0, n_episodes)))
    return {
        "timer": {**success_summary(timer["success"], timer["failure"]), "plan": list(plan)},
        "oracle": {
            **success_summary(by_k[best_k]["success"], by_k[best_k]["failure"]),
            "k": best_k,
            "by_k": {k: float(v["success"].mean()) for k, v in by_k.items()},
        },
        "chance": success_summary(chance["success"], chance["failure"]),
    }
