"""Q-networks over a learned state: `QNetwork` (the paper's two layers) and `QEnsemble` (their mean).

Trained by `haptic_click.learn.qlearn.train_q`; saved and loaded by `haptic_click.store.checkpoint`
(`save_q`, `load_q`).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from .tensors import check_sizes


class QNetwork(nn.Module):
    """`Q(s_t, a)`: the value of choosing phase `a` as `a_{t+1}` in state `s_t`.

    Two fully connected layers (the paper's), with a ReLU between.

    Args:
        feature_dim: size F of the state.
        n_actions: number of phases.
        hidden: hidden width.
        reads: how many of the state's leading values the network reads (e.g. ``s_t`` of a
            state ``[s_t, h_t]``); None = all ``F``.
    """

    def __init__(self, feature_dim: int, n_actions: int = 3, hidden: int = 64, reads: int | None = None):
        super().__init__()
        check_sizes("QNetwork", feature_dim=feature_dim, n_actions=n_actions, hidden=hidden)
        self.feature_dim, self.n_actions, self.hidden = feature_dim, n_actions, hidden
        self.reads = check_reads("QNetwork", feature_dim, reads)
        width = feature_dim if reads is None else reads
        self.net = nn.Sequential(nn.Linear(width, hidden), nn.ReLU(), nn.Linear(hidden, n_actions))

    @property
    def config(self) -> dict[str, int]:
        """Constructor arguments."""
        out = {"feature_dim": self.feature_dim, "n_actions": self.n_actions, "hidden": self.hidden}
        if self.reads is not None:
            out["reads"] = self.reads
        return out

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        """[..., F] states -> [..., A] action values."""
        return self.net(s if self.reads is None else s[..., : self.reads])

    @property
    def networks(self) -> list["QNetwork"]:
        """The networks whose values are averaged: this one."""
        return [self]


class QEnsemble(nn.Module):
    """The mean of `size` `QNetwork`s of one shape: ``Q(s, a) = mean_m Q_m(s, a)``, less
    `pessimism` times their spread.

    Args:
        feature_dim: size F of the state.
        n_actions: number of phases.
        hidden: hidden width of every member.
        size: number of members (>= 2).
        reads: the leading values of the state every member reads (`QNetwork`); None = all.
        pessimism: k of the lower confidence bound ``mean_m Q_m(s, a) - k std_m Q_m(s, a)`` (the
            members' std, not Bessel-corrected) that `forward` returns; 0 = their mean. An action
            whose value the members disagree on counts for less, as in ensemble-based offline RL.
    """

    def __init__(
        self,
        feature_dim: int,
        n_actions: int = 3,
        hidden: int = 64,
        size: int = 2,
        pessimism: float = 0.0,
        reads: int | None = None,
    ):
        super().__init__()
        check_sizes("QEnsemble", size=size)
        if not (pessimism >= 0.0 and math.isfinite(pessimism)):
            raise ValueError(f"QEnsemble: pessimism must be a finite number >= 0, got {pessimism!r}")
        self.feature_dim, self.n_actions, self.hidden, self.size = feature_dim, n_actions, hidden, size
        self.pessimism = float(pessimism)
        self.reads = check_reads("QEnsemble", feature_dim, reads)
        self.members = nn.ModuleList(QNetwork(feature_dim, n_actions, hidden, reads) for _ in range(size))

    @classmethod
    def of(cls, members: list[QNetwork], pessimism: float = 0.0) -> "QEnsemble":
        """An ensemble holding (copies of) trained `members`."""
        first = members[0]
        ens = cls(first.feature_dim, first.n_actions, first.hidden, len(members), pessimism, first.reads)
        for mine, theirs in zip(ens.members, members):
            mine.load_state_dict(theirs.state_dict())
        return ens.eval()

    @property
    def config(self) -> dict[str, int | float]:
        """Constructor arguments."""
        out = {
            "feature_dim": self.feature_dim,
            "n_actions": self.n_actions,
            "hidden": self.hidden,
            "size": self.size,
            "pessimism": self.pessimism,
        }
        if self.reads is not None:
            out["reads"] = self.reads
        return out

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        """[..., F] states -> [..., A] mean action values (less `pessimism` times their std)."""
        values = self.each(s)
        if not self.pessimism:
            return values.mean(0)
        std, mean = torch.std_mean(values, dim=0, correction=0)
        return mean - self.pessimism * std

    def each(self, s: torch.Tensor) -> torch.Tensor:
        """[..., F] states -> [M, ..., A]: every member's action values.

        Member by member: on many states (a whole transition set) one batched product would
        hold every member's hidden layer at once, and allocating that costs more than the
        loop; `stacked_values` is for the members' own minibatches.
        """
        return torch.stack([m(s) for m in self.members])

    @property
    def networks(self) -> list[QNetwork]:
        """The members, in order."""
        return list(self.members)


def check_reads(who: str, feature_dim: int, reads: int | None) -> int | None:
    """`reads` if it is None or an integer in ``[1, feature_dim]``, else ValueError."""
    if reads is None:
        return None
    if isinstance(reads, bool) or not isinstance(reads, int) or not 1 <= reads <= feature_dim:
        raise ValueError(f"{who}: reads must be None or an integer in [1, {feature_dim}], got {reads!r}")
    return int(reads)


def stacked_values(nets: list[QNetwork], s: torch.Tensor) -> torch.Tensor:
    """Network ``m``'s action values of its own states ``s[m]``: ``[M, N, F] -> [M, N, A]``.

    One batched matrix product per layer for all ``M`` networks (the same numbers as
    ``torch.stack([nets[m](s[m]) for m in range(M)])``, with gradients to each network's own
    parameters), instead of ``M`` small ones: a jointly trained ensemble's updates are bound by
    the count of operations, not by their size.
    """
    if len(nets) == 1:
        return nets[0](s[0])[None]
    layers = [[net.net[i] for net in nets] for i in (0, 2)]
    h = s if nets[0].reads is None else s[..., : nets[0].reads]
    for k, group in enumerate(layers):
        w = torch.stack([layer.weight for layer in group]).transpose(1, 2)
        b = torch.stack([layer.bias for layer in group])[:, None]
        h = torch.baddbmm(b, h, w)
        if k == 0:
            h = torch.relu(h)
    return h
