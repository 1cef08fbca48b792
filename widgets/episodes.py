"""Episode dicts: one episode's arrays, from a dataset, a simulator run or a policy run.

The figures and apps of `widgets` and the 3D viewer (``widgets/viewer.py``) draw one
kind of *episode dict*, made here; `check_episode` validates the keys the viewer
needs (NaN rows of ``q_values`` mark steps without a decision). ``T`` steps of ``dt`` seconds; row ``t``
follows the package's time convention (the docs' "Time conventions" page; phase ``a_t`` executed, then
``o_t`` read, ``r_t`` the expert label):

| key | value |
|---|---|
| `knob` | knob name (str) or `None` |
| `obs` | float32 `[T, D]` normalised frames (D = 44 for the PR2) |
| `phase` | int64 `[T]` executed phase (0 hold, 1 rotate, 2 stop) |
| `rewards` | int8 `[T]` expert labels -1 / 0 / +1 |
| `knob_angle`, `gripper_angle` | float `[T]` knob travel and wrist angle (rad), or `None` (no truth) |
| `contact_torque` | float `[T]` finger-knob torque (N·m), or `None` |
| `click`, `slip`, `wall` | bool `[T]` events of the step, or `None` |
| `click_step` | int, step of the click (-1: none or unknown) |
| `stop_step` | int, first stopped step (-1: never stopped) |
| `success` | bool |
| `outcome` | `"success"` or a failure reason (`sim.FAILURES`) |
| `dt` | control period (s), 0.05 |
| `raw` | int `[T, 44]` raw counts before normalisation, or `None` |
| `q_values` | float `[T, 3]` `Q(s_t, a)` that chose `a_{t+1}` (NaN rows: no decision), or `None` |
| `chosen` | int `[T]` the phase the policy asked for at `t` (`a_{t+1}`; -1 at the last row), or `None` |
| `name` | a label for menus (str) |

Numpy only (no plotly), so tests and scripts can build episodes cheaply.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from haptic_click import sim
from haptic_click.sim import LAYOUT, BatchSim, KnobEnv, KnobSpec, get_knob
from haptic_click.sim.batch import TRUTH_STEP_KEYS
from haptic_click.sim.physics import CONTROL_DT

PHASES = sim.PHASES  # the phase names a_t = 0, 1, 2 (one source: the simulator)
_PAD = LAYOUT.pad
_COLS = LAYOUT.center[_PAD, 2]  # across-pad position (mm) of every pad cell


def _empty(obs: np.ndarray, knob: str | None) -> dict[str, Any]:
    t = obs.shape[0]
    out: dict[str, Any] = {
        "knob": knob,
        "obs": obs,
        "phase": np.zeros(t, np.int64),
        "rewards": np.zeros(t, np.int8),
        "click_step": -1,
        "stop_step": -1,
        "success": False,
        "outcome": "",
        "dt": CONTROL_DT,
        "raw": None,
        "q_values": None,
        "chosen": None,
        "name": "",
    }
    for key in TRUTH_STEP_KEYS:
        out[key] = None
    return out


def episode_from_dataset(
    dataset, i: int, *, q_values: np.ndarray | None = None, knob: str | None = None, name: str = ""
) -> dict[str, Any]:
    """Episode ``i`` of a ``HapticDataset`` as an episode dict (its first ``lengths[i]`` rows).

    Ground truth (``dataset.truth``) is copied when present; a dataset of your
    own recordings without truth gives ``None`` for those keys. Anything with the
    dataset's arrays will do (``obs``, ``actions``, ``lengths``, ``success``; ``rewards``,
    ``truth`` and ``meta`` if it has them), e.g. the dict of ``sim.rollout``.

    Args:
        dataset: a ``HapticDataset``.
        i: episode index.
        q_values: ``[T, 3]`` Q-values to show with it (e.g. from a policy run on this row).
        knob: overrides ``meta["knob"]``.
        name: a label for menus.

    Returns:
        The episode dict (see the module docstring).
    """
    n = len(dataset.lengths)
    if not -n <= int(i) < n:
        raise IndexError(f"episode {i} out of range for a dataset of {n} episodes")
    i = int(i) % n
    length = int(dataset.lengths[i])
    truth, meta = getattr(dataset, "truth", None) or {}, getattr(dataset, "meta", None) or {}
    ep = _empty(np.asarray(dataset.obs[i, :length], np.float32), knob or meta.get("knob"))
    ep["phase"] = np.asarray(dataset.actions[i, :length], np.int64)
    if getattr(dataset, "rewards", None) is not None:
        ep["rewards"] = np.asarray(dataset.rewards[i, :length], np.int8)
    ep["success"] = bool(np.asarray(dataset.success)[i])
    ep["dt"] = float(meta.get("control_dt", meta.get("dt", CONTROL_DT)))
    ep["name"] = name
    if q_values is not None:
        ep["q_values"] = np.asarray(q_values)[:length]
    for key in TRUTH_STEP_KEYS:
        if key in truth and np.ndim(truth[key]) == 2:
            ep[key] = np.asarray(truth[key][i, :length])
    for key in ("click_step", "stop_step"):
        if key in truth:
            ep[key] = int(truth[key][i])
    if "failure" in truth:
        ep["outcome"] = str(truth["failure"][i]) or "success"
    else:
        ep["outcome"] = "success" if ep["success"] else "failure"
    return ep


def check_episode(episode: Mapping[str, Any]) -> dict[str, Any]:
    """Validate an episode dict for the 3D viewer and return a copy with numpy arrays.

    The viewer's keys (``T`` steps of ``dt`` seconds; row t: phase a_t was executed, then o_t was read):
        ``knob`` "stirrer" | "speaker" | "fan" (required); ``obs`` float [T, 44] in [-1, 1]
        (required; values outside are drawn saturated); ``phase`` int [T] in {0 hold,
        1 rotate, 2 stop}; ``knob_angle``, ``gripper_angle`` float [T] rad; ``click`` bool [T];
        ``q_values`` float [T, 3] or None (NaN rows: no decision at that step);
        ``outcome`` str ("success" or a failure reason);
        ``dt`` float (0.05); ``name`` str (a label for menus). Missing optional keys default
        to zeros / False / None / "" / 0.05 / "". Other keys (the table above) are kept as they are.

    Raises:
        ValueError: naming the field, for an unknown knob, a wrong shape or a non-finite value.
    """
    knob = episode.get("knob")
    if knob not in sim.KNOBS:
        raise ValueError(f"episode['knob']: {knob!r} is not one of {sorted(sim.KNOBS)}")
    obs = np.asarray(episode.get("obs"), dtype=np.float32)
    if obs.ndim != 2 or obs.shape[1] != sim.N_TAXELS or obs.shape[0] < 1:
        raise ValueError(f"episode['obs']: expected shape [T, {sim.N_TAXELS}], got {obs.shape}")
    T = obs.shape[0]

    def field(key: str, dtype: Any, shape: tuple[int, ...], default: Any) -> np.ndarray:
        value = episode.get(key)
        arr = np.full(shape, default, dtype) if value is None else np.asarray(value, dtype=dtype)
        if arr.shape != shape:
            raise ValueError(f"episode[{key!r}]: expected shape {list(shape)}, got {list(arr.shape)}")
        bad = np.isinf(arr) if key == "q_values" else ~np.isfinite(arr)  # NaN Q row: no decision
        if arr.dtype.kind == "f" and bad.any():
            raise ValueError(f"episode[{key!r}]: contains {'inf' if key == 'q_values' else 'NaN or inf'}")
        return arr

    out = {
        **episode,
        "knob": knob,
        "obs": field("obs", np.float32, (T, sim.N_TAXELS), 0.0),
        "phase": field("phase", np.int64, (T,), 0),
        "knob_angle": field("knob_angle", np.float64, (T,), 0.0),
        "gripper_angle": field("gripper_angle", np.float64, (T,), 0.0),
        "click": field("click", bool, (T,), False),
        "q_values": None if episode.get("q_values") is None else field("q_values", np.float64, (T, 3), 0.0),
        "outcome": str(episode.get("outcome") or ""),
        "dt": float(episode.get("dt") or 0.05),
        "name": str(episode.get("name") or ""),
    }
    if np.any((out["phase"] < 0) | (out["phase"] >= len(PHASES))):
        raise ValueError("episode['phase']: values must be 0 (hold), 1 (rotate) or 2 (stop)")
    if out["dt"] <= 0 or not np.isfinite(out["dt"]):
        raise ValueError(f"episode['dt']: must be > 0, got {out['dt']}")
    return out


def rest_episode(knob: str = "stirrer") -> dict[str, Any]:
    """One still frame: the gripper at rest on ``knob``, all cells at 0."""
    return check_episode({"knob": knob, "obs": np.zeros((1, sim.N_TAXELS)), "outcome": "no episode"})


def as_episodes(episodes: Any) -> list[dict[str, Any]]:
    """None, one episode dict, a sequence of them, or a HapticDataset -> list of checked dicts."""
    if episodes is None:
        return [rest_episode()]
    if isinstance(episodes, Mapping):
        return [check_episode(episodes)]
    if hasattr(episodes, "lengths") and hasattr(episodes, "obs"):
        return [check_episode(episode_from_dataset(episodes, i)) for i in range(len(episodes.lengths))]
    out = [check_episode(ep) for ep in episodes]
    if not out:
        raise ValueError("episodes: empty")
    return out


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
    ep = _empty(np.stack(frames).astype(np.float32), spec.name)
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
    ep = _empty(np.stack(frames).astype(np.float32), env.knob.name)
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


def summary_signals(obs) -> dict[str, np.ndarray]:
    """A few readable summaries of the 44 cells per frame.

    * ``finger 1 pad`` / ``finger 2 pad``: mean of the 15 pad cells;
    * ``column asymmetry``: (+z column - -z column) of the pads, averaged over
      both fingers in their own frames; the carried torque tilts it, and the
      click flips it for a frame or two.

    Args:
        obs: ``[T, 44]`` normalised frames.

    Returns:
        name -> ``[T]`` float array.
    """
    obs = np.asarray(obs, dtype=float)
    if obs.ndim != 2 or obs.shape[1] != 44:
        raise ValueError(f"summary_signals needs [T, 44] PR2 frames, got {list(obs.shape)}")
    plus, minus = _PAD[_COLS > 0], _PAD[_COLS < 0]
    asym = [obs[:, o + plus].mean(1) - obs[:, o + minus].mean(1) for o in (0, 22)]
    return {
        "finger 1 pad": obs[:, _PAD].mean(1),
        "finger 2 pad": obs[:, 22 + _PAD].mean(1),
        "column asymmetry": 0.5 * (asym[0] + asym[1]),
    }
