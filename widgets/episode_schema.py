"""The episode dict: one episode's arrays, its keys, and how to read one from a dataset.

The figures and apps of `widgets` and the 3D viewer (``widgets/viewer.py``) draw one
kind of *episode dict*, made here from a dataset and in `episodes` from simulator and
policy runs; `check_episode` validates the keys the viewer needs (NaN rows of
``q_values`` mark steps without a decision). ``T`` steps of ``dt`` seconds; row ``t``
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

Numpy only (no plotly), so tests and scripts can build episodes cheaply. Import these names from
`episodes`, which re-exports them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from haptic_click import sim
from haptic_click.sim import LAYOUT, PHASES, TRUTH_STEP_KEYS
from haptic_click.sim.physics import CONTROL_DT

_PAD = LAYOUT.pad
_COLS = LAYOUT.center[_PAD, 2]  # across-pad position (mm) of every pad cell


def empty_episode(obs: np.ndarray, knob: str | None) -> dict[str, Any]:
    """An episode dict of the frames ``obs`` ``[T, D]`` with every other key at its default (no truth)."""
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
    ep = empty_episode(np.asarray(dataset.obs[i, :length], np.float32), knob or meta.get("knob"))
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
