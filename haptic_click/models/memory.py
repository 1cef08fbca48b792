"""`PriorMemory`: a deterministic memory in the deep POMDP's prior (the deterministic path of
PlaNet's RSSM), ``h_t = GRU(h_{t-1}, [s_{t-1}, a_t])`` with ``h_1 = 0``.

The transition then reads it, ``p(s_t | s_{t-1}, a_t, h_t)``; the state a policy reads and a
rollout carries is ``[s_t, h_t]``. During training the memory runs over the posterior samples, in
`features`, the online filter and `predict` over the posterior means, in rollouts over the
rollout's own states.
"""

from __future__ import annotations

import torch
from torch import nn


class PriorMemory(nn.Module):
    """``h_t = GRU(h_{t-1}, [s_{t-1}, a_t])``, ``h_1 = 0``.

    Args:
        latent_dim: ``S``.
        action_dim: width of the embedded action (``A``).
        memory_dim: ``M``.
    """

    def __init__(self, latent_dim: int, action_dim: int, memory_dim: int):
        super().__init__()
        self.memory_dim = int(memory_dim)
        self.gru = nn.GRU(latent_dim + action_dim, memory_dim, batch_first=True)

    def sequence(self, states: torch.Tensor, action_onehot: torch.Tensor) -> torch.Tensor:
        """``h_t`` of every step from the states ``[B, T, S]`` and actions ``[B, T, A]``: ``[B, T, M]``
        (``h_1 = 0``; ``h_t`` reads ``s_<t`` and ``a_<=t``)."""
        b = states.shape[0]
        first = states.new_zeros(b, 1, self.memory_dim)
        if states.shape[1] < 2:
            return first
        out, _ = self.gru(torch.cat([states[:, :-1], action_onehot[:, 1:]], dim=-1))
        return torch.cat([first, out], dim=1)

    def advance(self, state: torch.Tensor, action_onehot: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        """``h_{t+1}`` from ``s_t``, ``a_{t+1}`` and ``h_t`` (``[..., S]``, ``[..., A]``, ``[..., M]``):
        one step of the same GRU, by its cell."""
        g = self.gru
        lead = memory.shape[:-1]
        x = torch.cat([state, action_onehot], dim=-1).reshape(-1, g.input_size)
        h = memory.reshape(-1, self.memory_dim)
        h = torch.gru_cell(x, h, g.weight_ih_l0, g.weight_hh_l0, g.bias_ih_l0, g.bias_hh_l0)
        return h.reshape(*lead, self.memory_dim)
