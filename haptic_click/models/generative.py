"""The generative factors of the deep POMDP (paper §III-A).

``p(s_1) = N(0, I)``, then for every step

* `TransitionModel`  ``p(s_t | s_{t-1}, a_t)``,
* `ObservationModel` ``p(o_t | s_t)``,
* `RewardModel`      ``p(r_t | s_t)``,

each a two-layer MLP with a Gaussian head (the reward head is categorical by
default; the paper's Gaussian is an option).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from .gaussian import gaussian_log_prob, laplace_log_prob, mlp, positive_std

REWARD_HEADS = ("categorical", "gaussian")
OBSERVATION_NOISES = ("gaussian", "laplace")


class TransitionModel(nn.Module):
    """``p(s_t | s_{t-1}, a_t) = N(f_mu(s_{t-1}, a_t), diag f_sigma(s_{t-1}, a_t)^2)``.

    Args:
        latent_dim: ``S``.
        n_actions: ``A`` (actions enter one-hot).
        hidden_dim: width of the MLP.
        std_floor: lower bound of ``f_sigma`` (0 = only a numerical guard).
        identity_init: parameterise the mean as ``s_{t-1} + MLP(s_{t-1}, a_t)``
            with the last layer zero-initialised, so that the model starts as
            the identity map (a helper from later work; off in the paper).
    """

    def __init__(
        self, latent_dim: int, n_actions: int, hidden_dim: int, std_floor: float = 0.0, identity_init: bool = False
    ):
        super().__init__()
        self.latent_dim = latent_dim
        self.n_actions = n_actions
        self.std_floor = std_floor
        self.identity_init = identity_init
        self.net = mlp(latent_dim + n_actions, hidden_dim, 2 * latent_dim)
        if identity_init:
            last = self.net[-1]
            nn.init.zeros_(last.weight[:latent_dim])
            nn.init.zeros_(last.bias[:latent_dim])

    def forward(self, prev_state: torch.Tensor, action_onehot: torch.Tensor):
        """Mean and std of the next state.

        Args:
            prev_state: ``s_{t-1}``, ``[..., S]``.
            action_onehot: ``a_t`` one-hot, ``[..., A]``.

        Returns:
            ``(mean, std)``, each ``[..., S]``.
        """
        out = self.net(torch.cat([prev_state, action_onehot], dim=-1))
        mean, raw_std = out.split(self.latent_dim, dim=-1)
        if self.identity_init:
            mean = prev_state + mean
        return mean, positive_std(raw_std, self.std_floor)


class ObservationModel(nn.Module):
    """``p(o_t | s_t) = N(g_mu(s_t), diag g_sigma(s_t)^2)`` over the ``D`` tactile values.

    With ``context_dim > 0`` the MLP also reads a context vector beside the state
    (``p(o_t | s_t, c_t)``; the deep POMDP's option: the previous frame).

    Args:
        latent_dim: ``S``.
        obs_dim: ``D``.
        hidden_dim: width of the MLP.
        std_floor: lower bound of ``g_sigma`` (0 = only a numerical guard).
        context_dim: width ``C`` of the context (0 = none, the paper).
        zero_init_mean: zero-initialise the last layer's mean part, so that ``g_mu`` starts at
            0 (for a decoder of the frame's change: the persistence forecast).
        noise: ``"gaussian"`` (the paper) or ``"laplace"``: ``g_mu`` is then the location and
            ``g_sigma`` the scale ``b`` of a Laplace density per value, whose maximum-likelihood
            location is the conditional median (a change that most steps do not have, such as a
            sensor update between plateaus, is predicted as none) and which a step at contact
            pulls less than a square does.
        gate: multiply ``g_mu`` by a learned scalar ``sigmoid(g_gate(s_t, c_t))`` per frame, so
            that a decoder of the frame's change can say "no change at all" (a sensor that holds
            every channel between its updates) without cancelling ``D`` outputs one by one.
    """

    def __init__(
        self,
        latent_dim: int,
        obs_dim: int,
        hidden_dim: int,
        std_floor: float = 0.0,
        context_dim: int = 0,
        zero_init_mean: bool = False,
        noise: str = "gaussian",
        gate: bool = False,
    ):
        super().__init__()
        if noise not in OBSERVATION_NOISES:
            raise ValueError(f"observation noise must be one of {OBSERVATION_NOISES}, got {noise!r}")
        self.noise = noise
        self.obs_dim = obs_dim
        self.std_floor = std_floor
        self.context_dim = int(context_dim)
        self.gate = bool(gate)
        self.net = mlp(latent_dim + self.context_dim, hidden_dim, 2 * obs_dim + int(self.gate))
        if zero_init_mean:
            last = self.net[-1]
            nn.init.zeros_(last.weight[:obs_dim])
            nn.init.zeros_(last.bias[:obs_dim])

    def forward(self, state: torch.Tensor, context: torch.Tensor | None = None):
        """Mean and std of the observation.

        Args:
            state: ``s_t``, ``[..., S]``.
            context: ``[..., C]`` (required when ``context_dim > 0``, ignored otherwise).

        Returns:
            ``(mean, std)``, each ``[..., D]``.

        Raises:
            ValueError: a context model called without its context.
        """
        if self.context_dim:
            if context is None:
                raise ValueError(
                    f"this observation model reads a context of width {self.context_dim} "
                    "(the previous frame) beside the state: pass it"
                )
            state = torch.cat([state, context.expand(*state.shape[:-1], -1)], dim=-1)
        out = self.net(state)
        mean, raw_std = out[..., : self.obs_dim], out[..., self.obs_dim : 2 * self.obs_dim]
        if self.gate:
            mean = mean * torch.sigmoid(out[..., -1:])
        return mean, positive_std(raw_std, self.std_floor)

    def log_prob(self, obs: torch.Tensor, state: torch.Tensor, context: torch.Tensor | None = None) -> torch.Tensor:
        """``log p(o_t | s_t)`` summed over the ``D`` values (Gaussian or Laplace, see ``noise``).

        Args:
            obs: ``[..., D]``.
            state: ``[..., S]``.
            context: ``[..., C]`` (see `forward`).

        Returns:
            ``[...]``.
        """
        mean, std = self(state, context)
        return (laplace_log_prob if self.noise == "laplace" else gaussian_log_prob)(obs, mean, std)


class RewardModel(nn.Module):
    """``p(r_t | s_t)``: categorical over the labels -1/0/+1, or the paper's Gaussian.

    The expert label takes three values, so by default the head is a
    categorical over ``n_classes`` (class ``r + 1``); with
    ``head="gaussian"`` it is ``N(r_t; h_mu(s_t), h_sigma(s_t)^2)`` on the
    label as a real number, as in the paper.

    Args:
        latent_dim: ``S``.
        hidden_dim: width of the MLP.
        head: ``"categorical"`` or ``"gaussian"``.
        n_classes: number of reward classes (categorical head), labels
            ``-1 .. n_classes - 2``.
        std_floor: lower bound of the Gaussian head's std.
    """

    def __init__(
        self, latent_dim: int, hidden_dim: int, head: str = "categorical", n_classes: int = 3, std_floor: float = 0.0
    ):
        super().__init__()
        if head not in REWARD_HEADS:
            raise ValueError(f"reward head must be one of {REWARD_HEADS}, got {head!r}")
        self.head = head
        self.n_classes = n_classes
        self.std_floor = std_floor
        self.net = mlp(latent_dim, hidden_dim, n_classes if head == "categorical" else 2)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        """Raw head output: logits ``[..., n_classes]`` or ``(mean, raw std)`` ``[..., 2]``."""
        return self.net(state)

    def log_prob(self, reward: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """``log p(r_t | s_t)``.

        Args:
            reward: labels ``[...]`` (int, -1/0/+1).
            state: ``[..., S]``.

        Returns:
            ``[...]``.
        """
        out = self(state)
        if self.head == "categorical":
            # clamp only guards padded steps (masked out later); datasets validate real labels
            cls = (reward.long() + 1).clamp(0, self.n_classes - 1)
            return -F.cross_entropy(out.flatten(0, -2), cls.flatten(), reduction="none").view(cls.shape)
        mean, raw_std = out[..., :1], out[..., 1:]
        return gaussian_log_prob(reward.float()[..., None], mean, positive_std(raw_std, self.std_floor))

    def expected(self, state: torch.Tensor) -> torch.Tensor:
        """Expected reward ``E[r_t | s_t]``, ``[...]``."""
        out = self(state)
        if self.head == "categorical":
            labels = torch.arange(self.n_classes, dtype=out.dtype, device=out.device) - 1.0
            return (out.softmax(-1) * labels).sum(-1)
        return out[..., 0]
