"""The transition sets of Algorithm 1: `D_gt` from recorded sequences, `D_explore` through the
learned transition, and their Bellman targets.

A transition is `<s_t, a_{t+1}, r_{t+1}, s_{t+1}>` with the phase `a_t` executed at `s_t`: the plan
only moves forward, so with `forward_only` the actions below the current phase are the same as it
(`allowed_actions`), and exploration and the Bellman max run over the others.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

from ..data.dataset import HapticDataset
from ..models.base import Representation
from ..models.qnetwork import QNetwork


@dataclass
class Transitions:
    """A set of transitions `<s, a, r, s', done>` (all tensors share the first dim)."""

    s: torch.Tensor
    a: torch.Tensor
    r: torch.Tensor
    s2: torch.Tensor
    done: torch.Tensor
    phase: torch.Tensor
    """The phase executed at `s` (a_t): actions below it are the same as it."""

    def __len__(self) -> int:
        return self.s.shape[0]

    @staticmethod
    def cat(parts: list["Transitions"]) -> "Transitions":
        """Concatenate transition sets."""
        return Transitions(*(torch.cat([getattr(p, f.name) for p in parts]) for f in dataclasses.fields(Transitions)))


def take_rows(parts: list[Transitions], rows: torch.Tensor) -> Transitions:
    """``Transitions.cat(parts)`` at the flat indices `rows` [K], without building the concatenation.

    Algorithm 1 draws a few thousand transitions a step from `D_gt` and `D_explore` together;
    copying both into one set each iteration cost a quarter of the LSTM's Q-learning (256 features
    per state). Returns the same rows, in the same order, as indexing the concatenation.
    """
    if len(parts) == 1:
        return Transitions(*(getattr(parts[0], f.name).index_select(0, rows) for f in dataclasses.fields(Transitions)))
    where, start = [], 0
    for part in parts:  # the positions of `rows` in each part, and the part's own indices there
        hit = torch.nonzero((rows >= start) & (rows < start + len(part))).squeeze(1)
        where.append((hit, rows[hit] - start))
        start += len(part)

    def pick(name: str) -> torch.Tensor:
        first = getattr(parts[0], name)
        out = first.new_empty((len(rows), *first.shape[1:]))
        for part, (hit, own) in zip(parts, where):
            out[hit] = getattr(part, name).index_select(0, own)
        return out

    return Transitions(*(pick(f.name) for f in dataclasses.fields(Transitions)))


def recorded_transitions(states: torch.Tensor, data: HapticDataset) -> tuple[Transitions, torch.Tensor]:
    """`D_gt`: every recorded transition of `data`, with given states.

    Args:
        states: [N, T, F] per-step states of the sequences.
        data: the sequences (actions, rewards, lengths).

    Returns:
        (transitions, success flag of each transition's sequence [M]).
    """
    n, t = data.actions.shape
    valid = torch.as_tensor(_transition_rows(data))
    acts = torch.as_tensor(data.actions, dtype=torch.long)
    rews = torch.as_tensor(data.rewards.astype(np.float32))
    last = torch.as_tensor(np.arange(1, t)[None, :] == (data.lengths[:, None] - 1))
    succ = torch.as_tensor(data.success)[:, None].expand(n, t - 1)
    pick = lambda x: x[valid]  # noqa: E731
    tr = Transitions(
        s=pick(states[:, :-1]),
        a=pick(acts[:, 1:]),
        r=pick(rews[:, 1:]),
        s2=pick(states[:, 1:]),
        done=pick(last).float(),
        phase=pick(acts[:, :-1]),
    )
    return tr, pick(succ)


def _transition_rows(data: HapticDataset) -> np.ndarray:
    """[N, T-1] bool: step ``t`` of sequence ``i`` is a transition (``t + 1`` inside its length), the
    rows `recorded_transitions` keeps, in its order when a ``[N, T-1]`` array is indexed with it."""
    return np.arange(data.actions.shape[1] - 1)[None, :] < (data.lengths[:, None] - 1)


def _first_stop(data: HapticDataset) -> np.ndarray:
    """[N] the first frame executed in the last phase (the stop), ``T`` where a sequence never stops."""
    stopped = (data.actions == data.n_actions - 1) & data.mask
    return np.where(stopped.any(1), stopped.argmax(1), data.actions.shape[1])


def failed_stop_starts(data: HapticDataset) -> torch.Tensor:
    """[M] bool over `recorded_transitions`' transitions: where a stop would have failed, read from the rewards.

    A sequence whose first -1 comes after its stop frame failed because of the stop (it stopped
    too soon; a failure while turning, too far, is marked at or before the stop). The knob turns
    one way, so any earlier stop of that sequence would have failed too: its transitions in the
    phase before the stop (``a_t = a_{t+1} = `` the stop's phase minus one), before the stop, are
    where exploring the stop has a known outcome, -1. No stop of a successful sequence is labelled.
    """
    t = data.actions.shape[1]
    first_stop = _first_stop(data)
    negative = (data.rewards < 0) & data.mask
    first_neg = np.where(negative.any(1), negative.argmax(1), t)
    failed_by_stop = (first_stop < t) & (first_neg > first_stop) & (first_neg < t)
    turning = data.n_actions - 2
    before = (np.arange(t - 1)[None, :] + 1 < first_stop[:, None]) & (data.actions[:, :-1] == turning)
    before &= data.actions[:, 1:] == turning
    return torch.as_tensor((before & failed_by_stop[:, None])[_transition_rows(data)])


def near_successful_stops(data: HapticDataset, margin: int) -> torch.Tensor:
    """[M] bool over `recorded_transitions`' transitions: the last `margin` steps before a successful stop.

    Stopping there instead, 1 to `margin` steps earlier than a stop that succeeded, may well have
    succeeded too (the click can have come already); the paper's exploration marks it -1.
    """
    t = data.actions.shape[1]
    first_stop = _first_stop(data)
    earlier = first_stop[:, None] - (np.arange(t - 1)[None, :] + 1)  # steps a stop at t + 1 comes earlier
    near = (data.success & (first_stop < t))[:, None] & (earlier >= 1) & (earlier <= margin)
    return torch.as_tensor(near[_transition_rows(data)])


EXPLORE_FROM = ("success", "all", "failed_stops", "success+failed_stops")
"""`explore_starts`' start sets (`QConfig.explore_from`)."""


def explore_starts(data: HapticDataset, explore_from: str = "success", margin: int = 0) -> torch.Tensor:
    """[M] bool over `recorded_transitions`' transitions: where `D_explore` starts (`QConfig.explore_from`,
    `QConfig.explore_margin`). It depends on the sequences only, not on their sampled states."""
    rows = _transition_rows(data)
    success = torch.as_tensor(np.broadcast_to(data.success[:, None], rows.shape)[rows])
    starts = {
        "success": lambda: success,
        "all": lambda: torch.ones_like(success),
        "failed_stops": lambda: failed_stop_starts(data),
        "success+failed_stops": lambda: success | failed_stop_starts(data),
    }[explore_from]()
    return starts & ~near_successful_stops(data, margin) if margin else starts


def allowed_actions(phase: torch.Tensor, n_actions: int, forward_only: bool = True) -> torch.Tensor:
    """[..., A] bool: the actions distinct in a state whose current phase is `phase` [...]."""
    a = torch.arange(n_actions)
    if not forward_only:
        return torch.ones(*phase.shape, n_actions, dtype=torch.bool)
    return a >= phase[..., None]


def explore_transitions(
    model: Representation,
    q: QNetwork,
    d_gt: Transitions,
    from_success: torch.Tensor,
    epsilon: float,
    generator: torch.Generator,
    forward_only: bool = True,
    imagined_reward: str = "penalty",
    deviation_done: bool = False,
) -> Transitions:
    """`D_explore`: epsilon-greedy actions from the states of the chosen recorded sequences.

    The reward is -1 where the action differs from the recorded one (or, with
    `imagined_reward="model"`, the model's expected reward at the imagined
    next state) and the recorded reward where it does not; the next state
    comes from the learned transition `model.step` for the chosen action (the
    recorded next state when the action is the recorded one).

    Args:
        model: the representation (its `step` is the learned transition).
        q: current Q-network (for the greedy part).
        d_gt: recorded transitions.
        from_success: [M] bool, which of them to explore from (the paper: successful sequences).
        epsilon: probability of a uniformly random (allowed) action.
        generator: randomness of the action choice.
        forward_only: choose only among the phases at or after the current one.
        imagined_reward: "penalty" (-1, the paper) or "model" (`model.expected_reward`).
        deviation_done: a deviation ends the transition (no bootstrap from the imagined state).
    """
    idx = torch.nonzero(from_success).squeeze(1)
    s, a_rec, phase = d_gt.s[idx], d_gt.a[idx], d_gt.phase[idx]
    ok = allowed_actions(phase, q.n_actions, forward_only)
    u = torch.rand(ok.shape, generator=generator).masked_fill(~ok, -1.0)
    a = u.argmax(dim=1)  # uniform among the allowed actions
    greedy = torch.nonzero(torch.rand(len(idx), generator=generator) >= epsilon).squeeze(1)
    with torch.no_grad():  # Q only where the greedy action is taken
        a[greedy] = q(s[greedy]).masked_fill(~ok[greedy], -torch.inf).argmax(dim=1)
    same = a == a_rec
    dev = torch.nonzero(~same).squeeze(1)  # only the deviations need the learned transition
    s2, r = d_gt.s2[idx], d_gt.r[idx]  # index copies: writing the deviations leaves d_gt as it is
    with torch.no_grad():
        imagined = model.step(s[dev], a[dev])
        s2[dev] = imagined
        r[dev] = model.expected_reward(imagined).to(r.dtype) if imagined_reward == "model" else -1.0
    done = torch.where(same, d_gt.done[idx], torch.full_like(d_gt.done[idx], float(deviation_done)))
    return Transitions(s=s, a=a, r=r, s2=s2, done=done, phase=phase)


def bellman_targets(q_target: QNetwork, tr: Transitions, gamma: float, forward_only: bool = True) -> torch.Tensor:
    """`r + gamma (1 - done) max_{a'} Q_target(s', a')` for every transition [M].

    With `forward_only` the max runs over `a' >= a` (the phase at `s'` is `a`).
    """
    with torch.no_grad():
        return td_targets(q_target(tr.s2), tr, gamma, forward_only)


def td_targets(
    next_values: torch.Tensor,
    tr: Transitions,
    gamma: float,
    forward_only: bool = True,
    select_values: torch.Tensor | None = None,
) -> torch.Tensor:
    """`bellman_targets` from the target network's values `next_values` [..., A] of `tr.s2` [..., F].

    With `select_values` (the online network's values of `tr.s2`, the same shape) the next action is
    the one they rank first and `next_values` only score it (double DQN, van Hasselt et al. 2016):
    the max of one noisy estimate is biased up, and here that bias favours rotating over stopping.
    """
    ok = allowed_actions(torch.maximum(tr.a, tr.phase), next_values.shape[-1], forward_only)
    if select_values is None:
        best = next_values.masked_fill(~ok, -torch.inf).max(dim=-1).values
    else:
        pick = select_values.masked_fill(~ok, -torch.inf).argmax(dim=-1, keepdim=True)
        best = next_values.gather(-1, pick).squeeze(-1)
    return tr.r + gamma * (1.0 - tr.done) * best
