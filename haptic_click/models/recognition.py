"""The recognition network ``q(s_t | o_<=t, a_<=t)`` (paper §III-B).

Two LSTMs, one over the observations and one over the one-hot actions,
whose outputs an MLP merges into the mean and std of a diagonal Gaussian. It
is a causal filter: step ``t`` never sees ``o_{t+1}`` or later, so all steps
are computed in one pass and the same network runs online, one step at a
time (`RecognitionState`, `RecognitionNet.step`).
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from .gaussian import mlp, positive_std

LSTMState = tuple[torch.Tensor, torch.Tensor]


@dataclasses.dataclass
class RecognitionState:
    """Carried state of both LSTMs, each ``(h, c)`` of shape ``[1, B, H]``."""

    obs: LSTMState | None = None
    act: LSTMState | None = None


def lstm_step(lstm: nn.LSTM, x: torch.Tensor, state: LSTMState | None) -> LSTMState:
    """One time step of a one-layer ``nn.LSTM`` by its cell (``torch.lstm_cell``).

    For one step at a small batch the cell is several times cheaper than
    ``nn.LSTM``'s oneDNN path; the values agree to float rounding.

    Args:
        lstm: a one-layer, unidirectional LSTM with biases.
        x: ``[B, I]`` input of the step.
        state: ``(h, c)``, each ``[1, B, H]`` (``None`` = zeros, as ``nn.LSTM``).

    Returns:
        ``(h, c)`` after the step, each ``[1, B, H]``.
    """
    if state is None:
        zeros = x.new_zeros(x.shape[0], lstm.hidden_size)
        h, c = zeros, zeros
    else:
        h, c = state[0][0], state[1][0]
    h, c = torch.lstm_cell(x, (h, c), lstm.weight_ih_l0, lstm.weight_hh_l0, lstm.bias_ih_l0, lstm.bias_hh_l0)
    return h[None], c[None]


class RecognitionNet(nn.Module):
    """``q(s_t | o_<=t, a_<=t) = N(mu_t, diag sigma_t^2)`` from two LSTMs and a merging MLP.

    Args:
        obs_dim: ``D``.
        n_actions: ``A``.
        latent_dim: ``S``.
        hidden_dim: hidden size of the observation LSTM and of the merging MLP.
        action_hidden_dim: hidden size of the action LSTM (actions are simple).
        std_floor: lower bound of ``sigma_t`` (0 = only a numerical guard).
        obs_reads_actions: the observation LSTM reads ``[o_t, a_t]``, so its memory of the frames
            can follow the phase they came in (the paper: ``o_t`` only; the actions meet the
            frames only in the merging MLP).
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        latent_dim: int,
        hidden_dim: int,
        action_hidden_dim: int = 16,
        std_floor: float = 0.0,
        obs_reads_actions: bool = False,
    ):
        super().__init__()
        self.latent_dim = latent_dim
        self.std_floor = std_floor
        self.obs_reads_actions = bool(obs_reads_actions)
        self.obs_lstm = nn.LSTM(obs_dim + (n_actions if obs_reads_actions else 0), hidden_dim, batch_first=True)
        self.act_lstm = nn.LSTM(n_actions, action_hidden_dim, batch_first=True)
        self.merge = mlp(hidden_dim + action_hidden_dim, hidden_dim, 2 * latent_dim)

    def forward(
        self, obs: torch.Tensor, action_onehot: torch.Tensor, state: RecognitionState | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, RecognitionState]:
        """Filtered posterior of every step.

        Args:
            obs: ``[B, T, D]``.
            action_onehot: ``[B, T, A]`` (row ``t`` holds ``a_t``).
            state: LSTM state after earlier steps (``None`` = start of episodes).

        Returns:
            ``(mean, std, state)``: ``[B, T, S]`` each, and the state after the
            last step (to continue online).
        """
        state = state or RecognitionState()
        h_obs, obs_state = self.obs_lstm(self._obs_input(obs, action_onehot), state.obs)
        h_act, act_state = self.act_lstm(action_onehot, state.act)
        return (*self._posterior(h_obs, h_act), RecognitionState(obs_state, act_state))

    def step(
        self, obs: torch.Tensor, action_onehot: torch.Tensor, state: RecognitionState | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, RecognitionState]:
        """`forward` of one time step, by the LSTMs' cells (`lstm_step`): the online filter's update.

        Args:
            obs: ``[B, D]``.
            action_onehot: ``[B, A]`` (``a_t``).
            state: LSTM state after earlier steps (``None`` = start of episodes).

        Returns:
            ``(mean, std, state)``: ``[B, S]`` each, and the state after the step.
        """
        state = state or RecognitionState()
        obs_state = lstm_step(self.obs_lstm, self._obs_input(obs, action_onehot), state.obs)
        act_state = lstm_step(self.act_lstm, action_onehot, state.act)
        return (*self._posterior(obs_state[0][0], act_state[0][0]), RecognitionState(obs_state, act_state))

    def _obs_input(self, obs: torch.Tensor, action_onehot: torch.Tensor) -> torch.Tensor:
        """What the observation LSTM reads: ``o_t``, or ``[o_t, a_t]`` (``obs_reads_actions``)."""
        return torch.cat([obs, action_onehot], dim=-1) if self.obs_reads_actions else obs

    def _posterior(self, h_obs: torch.Tensor, h_act: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean, std)`` of the merging MLP on both LSTMs' outputs ``[..., H]``."""
        out = self.merge(torch.cat([h_obs, h_act], dim=-1))
        mean, raw_std = out.split(self.latent_dim, dim=-1)
        return mean, positive_std(raw_std, self.std_floor)
