"""Closed-loop policies. Every one has `reset(n)` and `act(obs) -> action`.

`act` takes o_t ([44] or [n, 44]) and returns a_{t+1}; a policy remembers
its own last phase. The plan only moves forward (hold -> rotate -> stop), so
the learned policies choose among the phases at or after the current one.
None of them reads the simulator's ground truth.
"""

from __future__ import annotations

import numpy as np
import torch

from ..data.dataset import HapticDataset
from ..models.base import Representation
from ..learn.qlearn import QNetwork
from ..sim.controller import NominalPlan


def _as_frames(obs, n: int, obs_dim: int) -> tuple[np.ndarray, bool]:
    x = np.asarray(obs, dtype=np.float32)
    single = x.ndim == 1
    x = x[None] if single else x
    if x.ndim != 2 or x.shape != (n, obs_dim):
        raise ValueError(f"expected observations of shape ({obs_dim},) or ({n}, {obs_dim}), got {np.shape(obs)}")
    if not np.all(np.isfinite(x)):
        raise ValueError("observations must be finite")
    return x, single


def plan_hold_steps(data: HapticDataset) -> int:
    """The nominal plan's hold: the median number of hold steps in recorded sequences."""
    rot_start = np.array([np.argmax(a >= 1) for a in data.actions])
    return max(int(np.median(rot_start)) - 1, 0)


def fit_timer(data: HapticDataset, smooth: int = 2) -> NominalPlan:
    """The best blind timer for `data`'s knob, tuned on recorded sequences only.

    The stopwatch a user would try first: hold for the recorded plans' median
    hold, rotate a fixed number of steps, stop. The number of rotation steps
    maximises the success rate of recorded sequences that rotated within
    `smooth` steps of it (outcomes from the `success` flags; no ground truth
    is read). Collections that keep as many failures as successes shift every
    rate by the same odds factor, so the argmax is unaffected.

    Args:
        data: training sequences recorded with the nominal plan (the chance controller).
        smooth: half-width of the window of rotation counts pooled per candidate.

    Returns:
        a `NominalPlan(hold, rotate)` with `name = "timer"`.
    """
    rot = (np.asarray(data.actions) == 1).sum(axis=1)
    if not (rot > 0).any():
        raise ValueError("fit_timer needs sequences that rotate (phase 1)")
    ok = np.asarray(data.success, dtype=float)
    cands = np.arange(max(int(rot[rot > 0].min()), 1), int(rot.max()) + 1)
    rates = np.array(
        [ok[np.abs(rot - r) <= smooth].mean() if (np.abs(rot - r) <= smooth).any() else 0.0 for r in cands]
    )
    plan = NominalPlan(plan_hold_steps(data), int(cands[int(np.argmax(rates))]))
    plan.name = "timer"
    return plan


class LatentQPolicy:
    """Act greedily on `Q(s_t, ·)` with `s_t` filtered online by a representation.

    The recurrent state is carried from step to step (`model.filter`), never
    re-encoding the whole history, so a step costs one filter update and one
    Q evaluation. Works for ours and for the learned baselines alike.

    Args:
        model: a trained `Representation`.
        q: its `QNetwork`.
        name: label for tables.
        hold_steps: if given, the hold phase follows the nominal plan (hold for
            this many steps, then rotate) and Q decides only when to stop, the
            decision the paper learns; None lets Q choose every phase (with
            negative values a greedy Q may prefer to hold forever).

    Attributes:
        last_q: [n, 3] numpy Q-values of the last step (None before the first).
    """

    def __init__(self, model: Representation, q: QNetwork, name: str = "ours", hold_steps: int | None = None):
        if model.continuous_actions:
            raise ValueError(
                f"LatentQPolicy: the policy chooses discrete phases; {type(model).__name__} reads "
                f"continuous actions (width {model.n_actions})"
            )
        if q.feature_dim != model.feature_dim:
            raise ValueError(f"Q-network expects {q.feature_dim} features, the model gives {model.feature_dim}")
        if hold_steps is not None and hold_steps < 0:
            raise ValueError(f"hold_steps must be >= 0, got {hold_steps}")
        self.model, self.q, self.name, self.hold_steps = model.eval(), q.eval(), name, hold_steps
        self.reset()

    def reset(self, n: int = 1) -> None:
        """Start `n` new episodes."""
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self.n = n
        self.filter = self.model.filter(n)
        self.phase = np.zeros(n, dtype=np.int64)
        self.t = 0
        self.last_q = None

    def act(self, obs):
        """o_t -> a_{t+1} (int for one frame, else [n] int64)."""
        x, single = _as_frames(obs, self.n, self.model.obs_dim)
        with torch.inference_mode():  # no autograd bookkeeping at all (the same values as no_grad)
            feat = self.filter.step(torch.from_numpy(x), torch.from_numpy(self.phase))
            qv = self.q(feat).numpy()
        self.last_q = qv
        self.t += 1
        if self.hold_steps is not None and self.t <= self.hold_steps:
            a = np.zeros(self.n, dtype=np.int64)  # only "hold" is allowed
        else:
            floor = self.phase if self.hold_steps is None else np.maximum(self.phase, 1)
            # the greedy phase at or after the floor (the first of equal values, as argmax picks it)
            a = np.where(np.arange(qv.shape[1])[None, :] >= floor[:, None], qv, -np.inf).argmax(axis=1)
        self.phase = np.maximum(self.phase, a)
        return int(a[0]) if single else a


class ThresholdPolicy:
    """Stop at the first frame whose change exceeds a threshold (no learned state).

    The teaching baseline: hold for `hold` steps, rotate, and stop as soon as
    `||o_t - o_{t-1}||` exceeds `threshold` during rotation. `fit` tunes the
    threshold (and `hold`) on training sequences only, from their expert
    labels: a threshold is good when stopping right after its first trigger
    lands on a +1 frame.

    Args:
        threshold: change of the frame (L2 over the 44 values) that triggers the stop.
        hold: steps held before rotating.
    """

    name = "threshold"

    def __init__(self, threshold: float = 1.0, hold: int = 6, obs_dim: int = 44):
        self.threshold, self.hold, self.obs_dim = float(threshold), int(hold), obs_dim
        self.reset()

    @classmethod
    def fit(cls, data: HapticDataset, grid: int = 200) -> "ThresholdPolicy":
        """Tune the threshold on training sequences, from their frames, phases and labels only.

        Each sequence says where stopping was right: a stop labelled +1 was
        in time (a trigger at or before it scores), a stop labelled -1 with no
        failure before it was too early (a trigger before it is penalised),
        and a failure while still rotating (the first -1 frame) must be
        preceded by the trigger. The threshold with the best score wins.
        """
        change = np.linalg.norm(np.diff(data.obs, axis=1), axis=2)  # change at frame t = 1..T-1
        t = np.arange(1, data.padded_length)[None, :]
        rotating = (data.actions[:, 1:] == 1) & (t < data.lengths[:, None])
        stop = np.array([np.argmax(a == 2) if (a == 2).any() else -1 for a in data.actions])
        neg = data.rewards == -1
        first_neg = np.where(neg.any(axis=1), neg.argmax(axis=1), -1)
        cand = np.quantile(change[rotating], np.linspace(0.3, 0.999, grid))
        best, best_score = cand[-1], -np.inf
        for th in cand:
            trig = rotating & (change > th)
            stop_at = np.where(trig.any(axis=1), trig.argmax(axis=1) + 2, 10**9)  # frame of a_{t+1} = 2
            score = 0
            for i in range(len(data)):
                if stop[i] >= 0 and data.rewards[i, stop[i]] == 1:
                    score += stop_at[i] <= stop[i]
                elif first_neg[i] >= 0 and stop[i] >= 0 and first_neg[i] >= stop[i]:
                    score -= stop_at[i] <= stop[i]
                elif first_neg[i] >= 0:
                    score += stop_at[i] < first_neg[i]
            if score > best_score:
                best, best_score = th, score
        policy = cls(threshold=float(best), hold=plan_hold_steps(data), obs_dim=data.obs_dim)
        policy.train_score = float(best_score) / len(data)
        return policy

    def reset(self, n: int = 1) -> None:
        """Start `n` new episodes."""
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self.n, self.t = n, 0
        self.prev = None
        self.phase = np.zeros(n, dtype=np.int64)

    def act(self, obs):
        """o_t -> a_{t+1} (int for one frame, else [n] int64)."""
        x, single = _as_frames(obs, self.n, self.obs_dim)
        self.t += 1
        if self.prev is not None:
            trig = (self.phase == 1) & (np.linalg.norm(x - self.prev, axis=1) > self.threshold)
            self.phase = np.where(trig, 2, self.phase)
        self.prev = x
        self.phase = np.where((self.phase == 0) & (self.t > self.hold), 1, self.phase)
        return int(self.phase[0]) if single else self.phase.copy()


class QRecorder:
    """Wraps a policy that exposes `last_q` and keeps its Q-values of every step.

    Args:
        policy: e.g. a `LatentQPolicy`.

    Attributes:
        q: list of [n, A] arrays, one per `act` call since the last `reset`.
    """

    def __init__(self, policy):
        self.policy, self.q = policy, []

    def reset(self, n: int = 1) -> None:
        """Start `n` episodes and forget the recorded values."""
        self.policy.reset(n)
        self.q = []

    def act(self, obs):
        """The wrapped policy's action; records its `last_q`."""
        a = self.policy.act(obs)
        self.q.append(np.array(self.policy.last_q, dtype=float))
        return a
