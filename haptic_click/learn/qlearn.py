"""Offline deep Q-learning in a learned state space: the paper's Algorithm 1.

Transitions `<s_t, a_{t+1}, r_{t+1}, s_{t+1}>` come from recorded sequences,
with states from the representation's recognition network (reparameterised
samples, drawn anew every `resample_every` iterations): that is `D_gt`.
Every iteration also builds `D_explore`: from the states of *successful*
training sequences, an epsilon-greedy action; where it differs from the
recorded action the reward is -1 (the deviation penalty), else the recorded
reward; the next state comes from the learned transition `model.step`. DQN
updates with a target network then minimise `(r + gamma max_a Q'(s', a) -
Q(s, a))^2` on minibatches of `D_gt ∪ D_explore`. "Without exploration"
trains on `D_gt` alone.

The plan only moves forward (hold -> rotate -> stop; the environment executes
the largest phase asked so far), so in a state whose current phase is `p`
only the actions `a >= p` are distinct: exploration draws among them and the
Bellman target maximises over them (`forward_only=True`, the default; it
uses only the robot's own action history, never the simulator's state).
The transition sets and their targets are built in `transitions`; this module
holds the settings (`QConfig`), the loss and the training loop.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from ..store.checkpoint import load_q, save_q  # noqa: F401  (re-exported)
from ..data.dataset import HapticDataset
from ..models.base import Representation, seeded_init
from ..models.qnetwork import QEnsemble, QNetwork, stacked_values
from .transitions import (  # noqa: F401  (bellman_targets re-exported)
    EXPLORE_FROM,
    Transitions,
    allowed_actions,
    bellman_targets,
    explore_starts,
    explore_transitions,
    failed_stop_starts,
    near_successful_stops,
    recorded_transitions,
    take_rows,
    td_targets,
)


MEAN_Q_TRANSITIONS = 2048
"""`train_q`'s history reads ``mean_q`` from every k-th recorded transition, k = ``len(D_gt) // this``."""


@dataclass
class QConfig:
    """Settings of `train_q` (Algorithm 1)."""

    iterations: int = 150
    """Outer iterations (each rebuilds D_explore)."""
    updates_per_iteration: int = 8
    """DQN minibatch updates per iteration."""
    batch_size: int = 512
    """Transitions per minibatch."""
    gamma: float = 0.9
    """Discount factor."""
    lr: float = 1e-3
    """Adam learning rate of the Q-network."""
    hidden: int = 64
    """Width of the Q-network's hidden layer (two fully connected layers)."""
    epsilon: float = 0.3
    """Exploration rate of the epsilon-greedy actions in D_explore."""
    target_every: int = 5
    """Iterations between target-network updates."""
    resample_every: int = 10
    """Iterations between fresh reparameterised state samples of D_gt."""
    explore: bool = True
    """Build D_explore (False: the paper's "without exploration" ablation)."""
    forward_only: bool = True
    """Restrict exploration and the Bellman max to phases at or after the current one."""
    sample_states: bool = True
    """D_gt states are reparameterised samples (the paper); False uses the posterior means,
    which is what the closed-loop policy acts on."""
    explore_from: str = "success"
    """Where D_explore starts: "success" (the states of successful sequences, the paper), "all"
    (every sequence's), "failed_stops" (`transitions.failed_stop_starts`: the turning steps
    before a stop that failed, where stopping earlier would have failed too; no successful
    sequence's stop is labelled -1) or "success+failed_stops" (both)."""
    explore_margin: int = 0
    """Leave out of D_explore's starts the last `explore_margin` steps before every successful
    sequence's stop (`transitions.near_successful_stops`): stopping 1 to `explore_margin` steps
    earlier than a stop that succeeded may have succeeded too, and the -1 the paper gives it makes
    the policy stop late. 0 = the paper."""
    imagined_reward: str = "penalty"
    """Reward of an explored action that differs from the recorded one: "penalty" (the paper's
    -1) or "model" (the representation's own reward head at the imagined next state,
    `model.expected_reward(model.step(s, a))`; needs a model with a reward head)."""
    deviation_done: bool = False
    """End an imagined deviation there (no bootstrap from Q at a state no label ever reached)."""
    ensemble: int = 1
    """Q-networks (member ``m`` with seed ``seed + 1000 m``) whose Q-values are averaged
    (`QEnsemble`), trained as `ensemble_training` says; 1 = the paper's single network. Offline
    DQN's result varies a lot with its seed; the average of a few is far steadier."""
    ensemble_training: str = "independent"
    """How an ensemble is trained: "independent" (``ensemble`` full runs of Algorithm 1, the members'
    own state samples, exploration and minibatches) or "joint" (one run: the state samples and
    `D_explore`, explored greedily on the members' mean, are shared; every member draws its own
    minibatches and bootstraps from its own target network): about half the time of separate runs."""
    pessimism: float = 0.0
    """The trained ensemble acts on the lower bound ``mean - pessimism * std`` of its members'
    values (`QEnsemble`'s ``pessimism``; needs ``ensemble > 1``); training, exploration included,
    uses their mean. 0 = the mean."""
    double: bool = False
    """Double DQN targets: the next action is chosen by the network being trained and scored by
    its target network (`transitions.td_targets`); False = the paper's max over the target network."""
    reads: str = "state"
    """What the Q-network reads of the representation's state: "state" (all of it, the paper) or
    "latent" (the latent ``s_t`` without the prior's deterministic memory: the leading
    ``model.latent_dim`` values of ours' ``[s_t, h_t]`` with `HapticPOMDP`'s ``memory_dim``;
    rollouts still carry the whole state). A state without a memory is all latent: there the two
    are the same."""
    seed: int = 0
    """Seed of every random choice (samples, actions, minibatches, init)."""

    def validate(self) -> None:
        """Raise ValueError on an impossible setting."""
        for name in (
            "iterations",
            "updates_per_iteration",
            "batch_size",
            "hidden",
            "target_every",
            "ensemble",
            "resample_every",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"QConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"QConfig.gamma must be in [0, 1), got {self.gamma}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"QConfig.epsilon must be in [0, 1], got {self.epsilon}")
        if not (self.lr > 0.0 and math.isfinite(self.lr)):
            raise ValueError(f"QConfig.lr must be a positive finite number, got {self.lr}")
        if isinstance(self.explore_margin, bool) or self.explore_margin < 0:
            raise ValueError(f"QConfig.explore_margin must be an integer >= 0, got {self.explore_margin!r}")
        if self.explore_from not in EXPLORE_FROM:
            raise ValueError(
                f"QConfig.explore_from must be one of {', '.join(map(repr, EXPLORE_FROM))}, got {self.explore_from!r}"
            )
        if self.ensemble_training not in ("independent", "joint"):
            raise ValueError(
                f"QConfig.ensemble_training must be 'independent' or 'joint', got {self.ensemble_training!r}"
            )
        if not (self.pessimism >= 0.0 and math.isfinite(self.pessimism)):
            raise ValueError(f"QConfig.pessimism must be a finite number >= 0, got {self.pessimism!r}")
        if self.pessimism and self.ensemble < 2:
            raise ValueError("QConfig.pessimism needs an ensemble (QConfig.ensemble >= 2): one network has no spread")
        if self.reads not in ("state", "latent"):
            raise ValueError(f"QConfig.reads must be 'state' or 'latent', got {self.reads!r}")
        if self.imagined_reward not in ("penalty", "model"):
            raise ValueError(f"QConfig.imagined_reward must be 'penalty' or 'model', got {self.imagined_reward!r}")


def _minibatches(data: list[Transitions], count: int, size: int, gen: torch.Generator) -> Transitions:
    """`count` minibatches of `size` transitions drawn with replacement from the parts of `data` taken
    together (as from ``Transitions.cat(data)``), stacked: fields ``[count, size, ...]``."""
    n = sum(len(part) for part in data)
    idx = torch.randint(0, n, (count, min(size, n)), generator=gen)
    batch = take_rows(data, idx.reshape(-1))  # index_select: the same rows as x[idx], about 5x faster on wide states
    fields = (getattr(batch, f.name) for f in dataclasses.fields(Transitions))
    return Transitions(*(x.view(*idx.shape, *x.shape[1:]) for x in fields))


def dqn_loss(
    q: QNetwork | QEnsemble,
    q_target: QNetwork | QEnsemble,
    data: Transitions | list[Transitions],
    cfg: QConfig,
    gen: torch.Generator,
) -> torch.Tensor:
    """One minibatch's squared TD error; a jointly trained ensemble averages its members' own losses.

    `data` is one transition set or several drawn from as one (`D_gt` and `D_explore`).

    Each member of a `QEnsemble` draws its own minibatch and bootstraps from its own target
    network, so the members are the independent estimates an ensemble needs. All members are
    evaluated at once (`stacked_values`).
    """
    nets, target_nets = q.networks, q_target.networks
    batch = _minibatches([data] if isinstance(data, Transitions) else data, len(nets), cfg.batch_size, gen)
    with torch.no_grad():
        select = stacked_values(nets, batch.s2) if cfg.double else None
        target = td_targets(stacked_values(target_nets, batch.s2), batch, cfg.gamma, cfg.forward_only, select)
    pred = stacked_values(nets, batch.s).gather(2, batch.a[..., None]).squeeze(2)
    per_member = ((target - pred) ** 2).mean(1)
    total = torch.zeros(())
    for loss in per_member:  # summed in member order, as one network's loss after another
        total = total + loss
    return total / len(nets)


def q_reads(model: Representation, reads: str) -> int | None:
    """`QNetwork`'s ``reads`` for `QConfig.reads` on `model`: its ``latent_dim`` leading values when
    asked for the latent of a state that holds more (ours with a prior memory), else None (all)."""
    latent = getattr(model, "latent_dim", None)
    if reads == "state" or latent is None or latent >= model.feature_dim:
        return None
    return int(latent)


def train_q(
    model: Representation,
    dataset: HapticDataset,
    explore: bool = True,
    config: QConfig | None = None,
    progress: bool = True,
) -> tuple[QNetwork | QEnsemble, dict[str, Any]]:
    """Algorithm 1: offline deep Q-learning in the state space of `model`.

    Args:
        model: a trained representation (ours, LSTM, non-recurrent); frozen here.
        dataset: training sequences (never the evaluation episodes).
        explore: add D_explore each iteration (overrides `config.explore`).
        config: settings; None = `QConfig()`.
        progress: tqdm bar over iterations.

    Returns:
        (Q-network, history with per-iteration `loss`, `mean_q` (the mean of ``max_a Q(s, a)`` over
        D_gt after the iteration's updates, from every k-th transition: at least `MEAN_Q_TRANSITIONS`
        of them), `n_gt`, `n_explore`). With
        ``config.ensemble > 1``: a `QEnsemble`; trained "independent", the first member's history
        with every member's under ``"members"``; trained "joint", the one run's history (``loss``
        the members' mean).
    """
    if getattr(model, "continuous_actions", False) or getattr(dataset, "continuous_actions", False):
        raise ValueError(
            "train_q: Q-learning chooses among discrete phases (hold, rotate, stop); these actions are "
            "continuous vectors: learn the representation alone, or record phases as the actions"
        )
    cfg = dataclasses.replace(config or QConfig(), explore=explore)
    cfg.validate()
    if cfg.ensemble > 1 and cfg.ensemble_training == "independent":
        one = dataclasses.replace(cfg, ensemble=1, pessimism=0.0)  # a member alone has no spread
        runs = [
            train_q(model, dataset, explore, dataclasses.replace(one, seed=cfg.seed + 1000 * m), progress)
            for m in range(cfg.ensemble)
        ]
        ens = QEnsemble.of([q for q, _ in runs], cfg.pessimism)
        return ens, {**runs[0][1], "members": [h for _, h in runs]}
    if len(dataset) == 0 or not dataset.success.any() and cfg.explore:
        raise ValueError("train_q needs a dataset with at least one successful sequence to explore from")
    if cfg.explore and cfg.imagined_reward == "model" and not hasattr(model, "expected_reward"):
        raise ValueError(
            f"imagined_reward='model' needs a representation with a reward head; {type(model).__name__} has none"
        )
    if not (dataset.lengths > 1).any():
        raise ValueError("train_q needs sequences of at least 2 steps (every sequence has length 1: no transitions)")
    reads = q_reads(model, cfg.reads)
    gen = torch.Generator().manual_seed(cfg.seed)
    if cfg.ensemble > 1:  # joint: member m starts as the independent run's member m would
        members = []
        for m in range(cfg.ensemble):
            with seeded_init(cfg.seed + 1000 * m):
                members.append(QNetwork(model.feature_dim, model.n_actions, cfg.hidden, reads))
        q = QEnsemble.of(members).train()
    else:
        with seeded_init(cfg.seed):
            q = QNetwork(model.feature_dim, model.n_actions, cfg.hidden, reads)
    q_target = copy.deepcopy(q)
    opt = torch.optim.Adam(q.parameters(), lr=cfg.lr, foreach=True)  # one op per step for all tensors
    obs = torch.as_tensor(dataset.obs)
    acts = torch.as_tensor(dataset.actions, dtype=torch.long)
    was_training = model.training
    model.eval()
    history: dict[str, list] = {"loss": [], "mean_q": [], "n_gt": [], "n_explore": []}
    bar = tqdm(
        range(cfg.iterations), desc="Q-learning" + ("" if cfg.explore else " (no exploration)"), disable=not progress
    )
    d_gt = None
    starts = explore_starts(dataset, cfg.explore_from, cfg.explore_margin)  # the sequences', once
    with torch.no_grad():
        draw_states = model.feature_sampler(obs, acts)  # the recognition runs once: only the samples change
    for it in bar:
        if it % cfg.resample_every == 0:
            with torch.no_grad():
                states = draw_states(cfg.sample_states, gen)
            d_gt, _ = recorded_transitions(states, dataset)
        parts = [d_gt]
        if cfg.explore:
            parts.append(
                explore_transitions(
                    model, q, d_gt, starts, cfg.epsilon, gen, cfg.forward_only, cfg.imagined_reward, cfg.deviation_done
                )
            )
        losses = []
        for _ in range(cfg.updates_per_iteration):
            loss = dqn_loss(q, q_target, parts, cfg, gen)
            if not torch.isfinite(loss):
                raise RuntimeError(f"Q-learning diverged at iteration {it} (loss {loss.item()})")
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
        if (it + 1) % cfg.target_every == 0:
            q_target.load_state_dict(q.state_dict())
        with torch.no_grad():  # every k-th recorded transition: on the LSTM's 256 features all of them
            # cost a fifth of its Q-learning, for a curve the sample draws as well
            watch = slice(None, None, max(1, len(d_gt) // MEAN_Q_TRANSITIONS))
            ok = allowed_actions(d_gt.phase[watch], q.n_actions, cfg.forward_only)
            best = q(d_gt.s[watch]).masked_fill(~ok, -torch.inf).max(dim=1).values
            history["mean_q"].append(float(best.mean()))
        history["loss"].append(float(np.mean(losses)))
        history["n_gt"].append(len(d_gt))
        history["n_explore"].append(sum(len(part) for part in parts[1:]))
        bar.set_postfix(loss=f"{history['loss'][-1]:.3f}")
    model.train(was_training)
    q.eval()
    if cfg.ensemble > 1:
        q.pessimism = cfg.pessimism
    return q, history
