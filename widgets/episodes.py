"""Episode dicts of simulator runs: a fixed plan (`simulate_episode`) or a closed-loop policy (`policy_episode`).

The dict and its keys are `episode_schema`'s; its names are re-exported here, so
``haptic_click.widgets.episodes`` holds every way to make an episode dict: from a dataset
(`episode_from_dataset`), a run of the simulator, or a policy's run, and `check_episode`
(what the 3D viewer needs), `rest_episode`, `as_episodes` and `summary_signals`.
Numpy only (no plotly).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from haptic_click.sim import PHASES, TRUTH_STEP_KEYS, BatchSim, KnobEnv, KnobSpec, get_knob
from haptic_click.sim.physics import CONTROL_DT

from .episode_schema import (
    as_episodes,
    check_episode,
    empty_episode,
    episode_from_dataset,
    rest_episode,
    summary_signals,
)

__all__ = [
    "PHASES",
    "as_episodes",
    "check_episode",
    "empty_episode",
    "episode_from_dataset",
    "policy_episode",
    "rest_episode",
    "simulate_episode",
    "summary_signals",
]


def simulate_episode(
    knob: str | KnobSpec, seed: int = 0, hold_steps: int = 6, rotation_deg: float | None = None, max_steps: int = 160
) -> dict[str, Any]:
    """Run one simulator episode with a fixed plan: hold, rotate, stop.

    The plan is the chance controller's, with the rotation amount given
    instead of drawn, so changing the knob (``spec.replace(...)``) with a
    fixed seed and plan shows what the change alone does.

    Args:
        knob: knob name or ``KnobSpec``.
        seed: the episode's seed (knob, grasp and sensor variation).
        hold_steps: control steps held before rotating.
        rotation_deg: wrist rotation before stopping (degrees); default the
            middle of the knob's ``chance_rotation_deg``.
        max_steps: truncation.

    Returns:
        The episode dict, with ground truth and the raw counts (``raw``).
    """
    spec = get_knob(knob)
    if rotation_deg is None:
        rotation_deg = 0.5 * sum(spec.chance_rotation_deg)
    rotate = max(int(round(rotation_deg / spec.rotation_speed_dps / CONTROL_DT)), 1)
    sim = BatchSim(spec, [seed], max_steps=max_steps)
    frames, raws = [sim.reset()[0]], [sim.raw[0].copy()]
    phases, rewards = [0], [0]
    truth = {k: [sim.truth[k][0]] for k in TRUTH_STEP_KEYS}
    t = 0
    while not sim.done[0]:
        t += 1
        a = 0 if t <= hold_steps else (1 if t <= hold_steps + rotate else 2)
        obs, r, _, _ = sim.step(np.array([a]))
        frames.append(obs[0]), raws.append(sim.raw[0].copy())
        phases.append(int(sim.phase[0])), rewards.append(int(r[0]))
        for k in TRUTH_STEP_KEYS:
            truth[k].append(sim.truth[k][0])
    ep = empty_episode(np.stack(frames).astype(np.float32), spec.name)
    ep.update(
        phase=np.array(phases, np.int64),
        rewards=np.array(rewards, np.int8),
        raw=np.stack(raws),
        click_step=int(sim.click_step[0]),
        stop_step=int(sim.stop_step[0]),
        success=bool(sim.success[0]),
        outcome=sim.failure[0] or "success",
    )
    for k in TRUTH_STEP_KEYS:
        ep[k] = np.array(truth[k])
    return ep


def policy_episode(knob: str | KnobSpec, policy, seed: int = 0, max_steps: int = 160) -> dict[str, Any]:
    """Run one closed-loop ``KnobEnv`` episode with ``policy`` and record it.

    The policy sees only the observations: ``policy.reset()`` then
    ``policy.act(o_t) -> a_{t+1}`` every step. If it has a ``last_q``
    attribute (``[n, 3]`` array or ``None``) after ``act``, its first row is
    recorded as ``q_values[t]``.

    Args:
        knob: knob name or ``KnobSpec``.
        policy: anything with ``reset()`` and ``act(obs [44]) -> int``.
        seed: the episode's seed.
        max_steps: truncation.

    Returns:
        The episode dict with ``q_values`` (NaN rows where the policy had
        none, and at the last row, which has no decision) and ``chosen``.
    """
    env = KnobEnv(knob, max_steps=max_steps)
    obs, info = env.reset(seed=seed)
    policy.reset()
    frames, phases, rewards, chosen, qs = [obs], [0], [0], [], []
    truth = {k: [info[k]] for k in TRUTH_STEP_KEYS}
    done = False
    while not done:
        a = policy.act(obs)
        a = int(np.asarray(a).reshape(-1)[0])
        q = getattr(policy, "last_q", None)
        qs.append(np.full(3, np.nan) if q is None else np.asarray(q, float).reshape(-1, 3)[0])
        chosen.append(a)
        obs, r, term, trunc, info = env.step(a)
        done = term or trunc
        frames.append(obs), phases.append(int(env.sim.phase[0])), rewards.append(int(r))
        for k in TRUTH_STEP_KEYS:
            truth[k].append(info[k])
    ep = empty_episode(np.stack(frames).astype(np.float32), env.knob.name)
    q_values = np.vstack(qs + [np.full(3, np.nan)])
    ep.update(
        phase=np.array(phases, np.int64),
        rewards=np.array(rewards, np.int8),
        chosen=np.array(chosen + [-1], np.int64),
        q_values=None if np.isnan(q_values).all() else q_values,
        click_step=int(env.sim.click_step[0]),
        stop_step=int(env.sim.stop_step[0]),
        success=bool(info["success"]),
        outcome=info["failure"] or "success",
    )
    for k in TRUTH_STEP_KEYS:
        ep[k] = np.array(truth[k])
    return ep
