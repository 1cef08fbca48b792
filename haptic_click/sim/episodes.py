"""Running episodes to their end: `rollout` (any policy) and `collect_arrays` (the chance controller, as the paper
collected its data), as numpy arrays; the data layer wraps them (`haptic_click.data.collect`)."""

from __future__ import annotations

import math

import numpy as np
from tqdm.auto import tqdm

from .batch import TRUTH_STEP_KEYS, BatchSim
from .controller import ChanceController
from .knobs import KnobSpec, get_knob
from .physics import CONTROL_DT, PHASES
from .seeding import episode_seeds


EPISODE_TRUTH_KEYS = ("free_travel_deg", "speed_dps", "k_s")
"""Per-episode ground truth of the variation that moves the click in wrist time."""


def episode_truth(sim: BatchSim) -> dict[str, np.ndarray]:
    """[B] float32 arrays: rest position before the mechanism (deg), wrist speed (deg/s), pad coupling (N·m/rad)."""
    kp = sim.kp
    return {
        "free_travel_deg": np.degrees(kp["free_travel"]).astype(np.float32),
        "speed_dps": np.degrees(kp["speed"]).astype(np.float32),
        "k_s": kp["k_s"].astype(np.float32),
    }


def start(sim: BatchSim, policy) -> np.ndarray:
    """Reset `sim` and `policy` for its episodes; hand the simulator to a policy that reads the truth.

    Returns:
        the first frames o_0 [B, 44].
    """
    obs = sim.reset()
    policy.reset(sim.n)
    if getattr(policy, "reads_truth", False):  # the click oracle: an upper bound, not a policy
        policy.attach(sim)
    return obs


def rollout(sim: BatchSim, policy, progress: bool = False) -> dict[str, np.ndarray]:
    """Run every episode of `sim` to its end under `policy` (batched).

    Args:
        sim: a fresh `BatchSim` (it is reset here).
        policy: anything with `reset(n)` and `act(obs [n, 44]) -> [n]`.

    Returns:
        dict of padded arrays: obs [B, T, 44], actions [B, T], rewards [B, T],
        lengths [B], the per-step truth [B, T] and per-episode results.
    """
    obs = start(sim, policy)
    frames, acts, rews = [obs], [np.zeros(sim.n, np.int64)], [np.zeros(sim.n, np.int8)]
    truth = {k: [sim.truth[k]] for k in TRUTH_STEP_KEYS}
    lengths = np.ones(sim.n, dtype=np.int64)
    while not sim.done.all():
        live = ~sim.done
        a = np.where(live, policy.act(obs), 0)
        obs, r, _, _ = sim.step(a)
        lengths += live
        frames.append(obs), acts.append(np.where(live, sim.phase, 0)), rews.append(r)
        for k in TRUTH_STEP_KEYS:
            truth[k].append(sim.truth[k])
    t = np.arange(len(frames))[None, :]
    pad = t < lengths[:, None]
    out = {
        "obs": np.stack(frames, 1) * pad[..., None],
        "actions": np.stack(acts, 1) * pad,
        "rewards": (np.stack(rews, 1) * pad).astype(np.int8),
        "lengths": lengths,
        "success": sim.success.copy(),
        "failure": np.array([f or "" for f in sim.failure]),
        "click_step": sim.click_step.copy(),
        "stop_step": sim.stop_step.copy(),
        "direction": sim.kp["direction"].astype(np.int64),
        **episode_truth(sim),
    }
    for k in TRUTH_STEP_KEYS:
        out[k] = np.stack(truth[k], 1) * pad
    return out


def collect_arrays(
    knob: str | KnobSpec,
    n_success: int,
    n_failure: int,
    seed: int = 0,
    batch_size: int = 256,
    max_episodes: int = 20000,
    progress: bool = True,
) -> dict:
    """Collect episodes with the chance controller (the paper's procedure), as the arrays of a dataset.

    The procedure and the arguments are those of `haptic_click.data.collect`, which wraps the
    result in a `HapticDataset`: the first `n_success` successes and `n_failure` failures in
    episode order, every episode from its own seed (independent of `batch_size`).

    Returns:
        the keyword arguments of `HapticDataset`: ``obs`` float32 [N, T, 44], ``actions`` int64 [N, T],
        ``rewards`` int8 [N, T], ``lengths`` [N], ``success`` bool [N], ``truth`` (name -> [N, ...]) and ``meta``.
    """
    spec = get_knob(knob)
    if n_success < 0 or n_failure < 0 or n_success + n_failure == 0:
        raise ValueError("n_success and n_failure must be >= 0 and not both 0")
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size!r}")
    keep: list[tuple[int, dict, int]] = []
    got = {True: 0, False: 0}  # kept
    seen = {True: 0, False: 0}  # run
    want = {True: n_success, False: n_failure}
    start = 0
    bar = tqdm(total=n_success + n_failure, desc=f"collect {spec.name}", disable=not progress)
    while got[True] < n_success or got[False] < n_failure:
        if start >= max_episodes:
            raise RuntimeError(f"collect: only {got} after {start} episodes of {spec.name}")
        stop = min(start + next_batch(seen, got, want, batch_size), max_episodes)
        sim = BatchSim(spec, episode_seeds(seed, "collect", start, stop))
        ctrl = ChanceController(spec, episode_seeds(seed, "controller", start, stop))
        out = rollout(sim, ctrl)
        for b in range(sim.n):
            ok = bool(out["success"][b])
            seen[ok] += 1
            if got[ok] < want[ok]:
                got[ok] += 1
                keep.append((start + b, out, b))
                bar.update(1)
        start = stop
    bar.close()
    return _gather(spec, keep, seed, start)


BATCH_MIN = 16
"""The smallest batch `collect_arrays` runs (a batch has a fixed cost, about 40 episodes' worth)."""


def next_batch(seen: dict, got: dict, want: dict, batch_size: int) -> int:
    """How many episodes `collect_arrays` runs next: about what is still missing, at most `batch_size`.

    The first batch is the episodes still wanted (none can be kept without being run); later
    ones are 1.2 x the episodes that the outcome rates so far (smoothed: (k + 1) / (n + 2))
    expect to give the missing successes and failures. Which episodes are kept does not depend
    on this (episode order), only how many are run past the last one kept.

    Args:
        seen: {True: successes, False: failures} among the episodes run so far.
        got: the same, kept. want: the same, asked for.
        batch_size: the largest batch.

    Returns:
        the next batch's size: at most `batch_size`, at least `BATCH_MIN` (or `batch_size` if smaller).
    """
    run = seen[True] + seen[False]
    missing = {ok: want[ok] - got[ok] for ok in (True, False) if want[ok] > got[ok]}
    if run == 0:
        need = sum(missing.values())
    else:
        need = 1.2 * max(m * (run + 2) / (seen[ok] + 1) for ok, m in missing.items())
    return int(min(batch_size, max(BATCH_MIN, math.ceil(need))))


def _gather(spec: KnobSpec, keep, seed: int, n_run: int) -> dict:
    lengths = np.array([out["lengths"][b] for _, out, b in keep])
    t_max = int(lengths.max())
    after = np.arange(t_max)[None, :] >= lengths[:, None]  # [N, t_max] past each episode's end
    batches: list[tuple[dict, list[int]]] = []  # the kept rows of each batch, in episode order
    for _, out, b in keep:
        if not batches or batches[-1][0] is not out:
            batches.append((out, []))
        batches[-1][1].append(b)

    def gather(key):
        parts = []
        for out, rows in batches:
            v = out[key][rows, :t_max]
            parts.append(np.concatenate([v, np.zeros((len(rows), t_max - v.shape[1]) + v.shape[2:], v.dtype)], 1))
        x = np.concatenate(parts)
        x[after] = 0  # zeros after the end (a positive zero, whatever the batch's padding held)
        return x

    truth = {k: gather(k) for k in TRUTH_STEP_KEYS}
    for k in ("failure", "click_step", "stop_step", "direction") + EPISODE_TRUTH_KEYS:
        truth[k] = np.array([out[k][b] for _, out, b in keep])
    truth["episode"] = np.array([i for i, _, _ in keep], dtype=np.int64)
    meta = {
        "knob": spec.name,
        "seed": seed,
        "episodes_run": n_run,
        "controller": "chance",
        "control_dt": CONTROL_DT,
        "phases": list(PHASES),
    }
    return {
        "obs": gather("obs").astype(np.float32),
        "actions": gather("actions"),
        "rewards": gather("rewards"),
        "lengths": lengths,
        "success": np.array([out["success"][b] for _, out, b in keep]),
        "truth": truth,
        "meta": meta,
    }
