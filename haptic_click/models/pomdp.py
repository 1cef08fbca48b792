"""The deep variational POMDP of the paper (§III): generative model + recognition net.

``p(o, r, s | a) = p(s_1) prod_t p(s_t | s_{t-1}, a_t) p(o_t | s_t) p(r_t | s_t)``
with ``q(s_t | o_<=t, a_<=t)`` from `RecognitionNet`,
trained on the ELBO of `sequence_elbo`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from .base import (
    Batch,
    LossOptions,
    OnlineFilter,
    action_config,
    batch_mask,
    check_sizes,
    seeded_init,
)
from .gaussian import gaussian_kl, kl_to_standard_normal, standard_normal
from .generative import ObservationModel, RewardModel, TransitionModel
from .latent_gaussian import LatentGaussianModel
from .recognition import RecognitionNet, RecognitionState

GaussianFn = Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
LogProbFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def sequence_elbo(
    q_mean: torch.Tensor,
    q_std: torch.Tensor,
    obs: torch.Tensor,
    action_onehot: torch.Tensor,
    mask: torch.Tensor,
    transition: GaussianFn,
    obs_log_prob: LogProbFn,
    reward_log_prob: LogProbFn | None = None,
    rewards: torch.Tensor | None = None,
    noise: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
    options: LossOptions | None = None,
) -> dict[str, torch.Tensor]:
    """ELBO of every sequence of a batch, all time steps at once.

    ``ELBO = sum_t E_q[log p(o_t|s_t) + log p(r_t|s_t)] - KL(q(s_1) || N(0,I))
    - sum_{t>=2} KL(q(s_t) || p(s_t | s_{t-1}^{(l)}, a_t))`` with
    ``s^{(l)} = mu + sigma * eps`` one reparameterised sample per step. Steps
    where ``mask`` is False contribute nothing (selected with ``where``, so
    the values of padded steps, even non-finite ones, never reach the ELBO).

    Args:
        q_mean: ``[B, T, S]`` filtered posterior means.
        q_std: ``[B, T, S]`` posterior stds.
        obs: ``[B, T, D]``.
        action_onehot: ``[B, T, A]``.
        mask: ``[B, T]`` bool, True on valid steps (``mask[:, 0]`` must be True).
        transition: ``(s_{t-1}, a_t one-hot) -> (mean, std)`` of ``p(s_t | ...)``.
        obs_log_prob: ``(o_t, s_t) -> log p(o_t | s_t)`` ``[...]``.
        reward_log_prob: ``(r_t, s_t) -> log p(r_t | s_t)``; ``None`` = no reward term.
        rewards: ``[B, T]`` labels (needed with ``reward_log_prob``).
        noise: ``[B, T, S]`` standard-normal noise; drawn from ``generator`` if None.
        generator: randomness of the reparameterised samples.
        options: KL weight, free nats and overshooting; ``None`` = plain ELBO.

    Returns:
        Dict of ``[B]`` tensors: ``elbo``, ``obs_loglik``, ``reward_loglik``,
        ``kl_init``, ``kl_transition``, ``overshoot_loglik`` (0 when off),
        ``objective`` (the ELBO with the options applied; equals ``elbo``
        without options) and ``n_steps``.
    """
    opts = options or LossOptions()
    mask = mask.bool()
    zero = q_mean.new_zeros(())
    if noise is None:
        noise = standard_normal(tuple(q_mean.shape), generator, q_mean)
    states = q_mean + q_std * noise  # [B, T, S]

    kl_init = kl_to_standard_normal(q_mean[:, 0], q_std[:, 0])  # [B]
    p_mean, p_std = transition(states[:, :-1], action_onehot[:, 1:])
    kl_steps = gaussian_kl(q_mean[:, 1:], q_std[:, 1:], p_mean, p_std)  # [B, T-1]
    kl_steps = torch.where(mask[:, 1:], kl_steps, zero)

    obs_ll = torch.where(mask, obs_log_prob(obs, states), zero).sum(1)
    if reward_log_prob is not None:
        rew_ll = torch.where(mask, reward_log_prob(rewards, states), zero).sum(1)
    else:
        rew_ll = torch.zeros_like(obs_ll)

    overshoot = _overshoot_loglik(states, obs, action_onehot, mask, transition, obs_log_prob, opts)
    kl_trans = kl_steps.sum(1)
    elbo = obs_ll + rew_ll - kl_init - kl_trans

    if opts.free_nats > 0:
        kl_pen = kl_init.clamp(min=opts.free_nats) + torch.where(
            mask[:, 1:], kl_steps.clamp(min=opts.free_nats), zero
        ).sum(1)
    else:
        kl_pen = kl_init + kl_trans
    objective = obs_ll + opts.reward_weight * rew_ll - opts.kl_weight * kl_pen + opts.overshoot_weight * overshoot
    return {
        "elbo": elbo,
        "obs_loglik": obs_ll,
        "reward_loglik": rew_ll,
        "kl_init": kl_init,
        "kl_transition": kl_trans,
        "overshoot_loglik": overshoot,
        "objective": objective,
        "n_steps": mask.sum(1),
    }


def _overshoot_loglik(states, obs, action_onehot, mask, transition, obs_log_prob, opts):
    """Multi-step loss: ``mean_{k=1..K} log p(o_{t+k} | f_mu^k(s_t))`` summed over valid t."""
    b, t, _ = states.shape
    horizon = int(opts.overshoot_horizon)
    if horizon < 1:
        return states.new_zeros(b)
    a_pad = torch.cat([action_onehot, action_onehot[:, -1:].expand(b, horizon, -1)], 1)
    o_pad = torch.cat([obs, obs.new_zeros(b, horizon, obs.shape[-1])], 1)
    m_pad = torch.cat([mask, mask.new_zeros(b, horizon)], 1)
    z, total = states, states.new_zeros(b)
    for k in range(1, min(horizon, t - 1) + 1):  # later k have no target in this batch
        z = transition(z, a_pad[:, k : k + t])[0]
        valid = m_pad[:, k : k + t]
        ll = obs_log_prob(o_pad[:, k : k + t], z)
        total = total + torch.where(valid, ll, ll.new_zeros(())).sum(1)
    return total / horizon


class HapticPOMDP(LatentGaussianModel):
    """``p(o, r, s | a)`` with ``q(s_t | o_<=t, a_<=t)``: the paper's deep POMDP.

    Features are the filtered posterior (mean by default); `step` is
    the learned transition ``f_mu``. Time convention: row 0 (the reset frame)
    is the paper's step 1, whose posterior is compared to the prior
    ``N(0, I)``; ``features[:, t]`` summarises ``o_<=t, a_<=t`` and
    ``step(s_t, a_{t+1})`` gives ``s_{t+1}``.

    Args:
        obs_dim: ``D`` (44 for the two PR2 fingertips).
        n_actions: ``A`` (3 phases).
        latent_dim: ``S``.
        hidden_dim: width of every MLP and of the observation LSTM.
        action_hidden_dim: hidden size of the action LSTM.
        reward_head: ``"categorical"`` (default, 3 classes) or ``"gaussian"`` (paper).
        n_reward_classes: classes of the categorical head.
        std_floor: floor on every std (transition, observation, recognition,
            Gaussian reward); 0 = off (only :data:`~.gaussian.MIN_STD`). Later
            work suggests ~0.1 in normalised units.
        identity_init_transition: residual transition mean ``s + MLP``
            starting at the identity (later-work helper; off by default).
        observation_mode: ``"absolute"`` (the paper: ``p(o_t | s_t) = N(g_mu(s_t), g_sigma^2)``)
            or ``"delta"`` (``p(o_t | s_t, o_{t-1}) = N(o_{t-1} + g_mu(s_t), g_sigma^2)``: the
            decoder explains the change of the frame, so persistence is its zero; ``o_{-1} = 0``,
            the normalised reading at grasp). Predictions add the decoded changes to ``o_t``.
        recognition_change: the observation LSTM of the recognition network also reads the
            change of the frame ``o_t - o_{t-1}`` (a high-pass view that makes a transient such
            as a click salient; off = the paper's ``o_t`` only).
        seed: seed of the parameter initialisation.
        continuous_actions: actions are float vectors of width ``n_actions`` (e.g. joint
            velocities), read as they are; False (the paper): ``n_actions`` phases, one-hot.
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        latent_dim: int = 16,
        hidden_dim: int = 128,
        action_hidden_dim: int = 16,
        reward_head: str = "categorical",
        n_reward_classes: int = 3,
        std_floor: float = 0.0,
        identity_init_transition: bool = False,
        observation_mode: str = "absolute",
        recognition_change: bool = False,
        seed: int = 0,
        continuous_actions: bool = False,
    ):
        super().__init__()
        check_sizes("HapticPOMDP", obs_dim=obs_dim, n_actions=n_actions, latent_dim=latent_dim,
                    hidden_dim=hidden_dim, action_hidden_dim=action_hidden_dim, n_reward_classes=n_reward_classes)
        if observation_mode not in ("absolute", "delta"):
            raise ValueError(f"observation_mode must be 'absolute' or 'delta', got {observation_mode!r}")
        self.observation_mode = str(observation_mode)
        self.recognition_change = bool(recognition_change)
        self._config = dict(
            obs_dim=int(obs_dim), n_actions=int(n_actions), latent_dim=int(latent_dim),
            hidden_dim=int(hidden_dim), action_hidden_dim=int(action_hidden_dim),
            reward_head=str(reward_head), n_reward_classes=int(n_reward_classes),
            std_floor=float(std_floor), identity_init_transition=bool(identity_init_transition),
            observation_mode=str(observation_mode), recognition_change=bool(recognition_change),
            seed=int(seed), **action_config(continuous_actions),
        )  # fmt: skip
        self.continuous_actions = bool(continuous_actions)
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        self.latent_dim = self.feature_dim = int(latent_dim)
        with seeded_init(seed):
            self.transition = TransitionModel(
                latent_dim, n_actions, hidden_dim, std_floor, identity_init_transition
            )
            self.observation = ObservationModel(latent_dim, obs_dim, hidden_dim, std_floor)
            self.reward = RewardModel(
                latent_dim, hidden_dim, reward_head, n_reward_classes, std_floor
            )
            self.recognition = RecognitionNet(
                obs_dim * (2 if recognition_change else 1), n_actions, latent_dim, hidden_dim,
                action_hidden_dim, std_floor,
            )

    # -- inference ---------------------------------------------------------
    def recognition_inputs(self, obs: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
        """What the observation LSTM reads: ``o_t``, or ``[o_t, o_t - o_{t-1}]`` (`recognition_change`).

        Args:
            obs: ``[B, T, D]`` frames.
            prev: ``[B, T, D]`` the frames one step earlier (zeros before the first).
        """
        return torch.cat([obs, obs - prev], dim=-1) if self.recognition_change else obs

    def encode(self, obs: Any, actions: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """Filtered posterior ``q(s_t | o_<=t, a_<=t)`` of every step.

        Args:
            obs: ``[B, T, D]``.
            actions: ``[B, T]``.

        Returns:
            ``(mean, std)``, each ``[B, T, S]``.
        """
        obs = self.obs_tensor(obs)
        mean, std, _ = self.recognition(self.recognition_inputs(obs, previous_frames(obs)),
                                        self.embed_actions(actions))
        return mean, std

    def elbo(
        self,
        batch: Batch,
        generator: torch.Generator | None = None,
        options: LossOptions | None = None,
        noise: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """Every term of the ELBO per sequence (see `sequence_elbo`).

        Args:
            batch: ``obs [B,T,D]``, ``actions [B,T]``, ``rewards [B,T]``, ``mask [B,T]``.
            generator: randomness of the reparameterised samples.
            options: training-time switches (``None`` = plain ELBO).
            noise: explicit ``[B, T, S]`` noise instead of drawing it.

        Returns:
            Dict of ``[B]`` tensors (``elbo``, ``obs_loglik``, ``reward_loglik``,
            ``kl_init``, ``kl_transition``, ``overshoot_loglik``, ``objective``, ``n_steps``).
        """
        obs = self.obs_tensor(batch["obs"])
        a1h = self.embed_actions(batch["actions"])  # one-hot phases, or the continuous vectors
        q_mean, q_std, _ = self.recognition(self.recognition_inputs(obs, previous_frames(obs)), a1h)
        # "delta": every target is the frame's change, also the k-step ones of overshooting
        # (f_mu^k(s_t) decodes the change o_{t+k} - o_{t+k-1}: the step the rollout sums)
        target = obs - previous_frames(obs) if self.observation_mode == "delta" else obs
        return sequence_elbo(
            q_mean, q_std, target, a1h, batch_mask(batch),
            self.transition, self.observation.log_prob,
            self.reward.log_prob, batch["rewards"], noise, generator, options,
        )  # fmt: skip

    def loss(self, batch, generator=None, options=None):
        """Negative ELBO objective per valid step, and its terms (nats per step)."""
        terms = self.elbo(batch, generator, options)
        n = terms.pop("n_steps").sum().clamp(min=1)
        loss = -terms["objective"].sum() / n
        out = {k: float(v.detach().sum() / n) for k, v in terms.items()}
        out["kl"] = out["kl_init"] + out["kl_transition"]
        return loss, out

    # -- generative model (features, step, decode, predict: LatentGaussianModel) ----
    def expected_reward(self, state: torch.Tensor) -> torch.Tensor:
        """``E[r | s]`` under the reward head, ``[..., S] -> [...]``."""
        return self.reward.expected(state)

    def filter(self, batch_size: int) -> POMDPFilter:
        """Online recognition filter (see `POMDPFilter`)."""
        return POMDPFilter(self, batch_size)


def previous_frames(obs: torch.Tensor) -> torch.Tensor:
    """``o_{t-1}`` for every step of ``[B, T, D]`` frames (zeros before the first)."""
    return torch.cat([torch.zeros_like(obs[:, :1]), obs[:, :-1]], dim=1)


class POMDPFilter(OnlineFilter):
    """Online ``q(s_t | o_<=t, a_<=t)``: carries both LSTM states; returns the mean.

    After each `step`, ``self.std`` holds the posterior std ``[B, S]``.
    """

    def __init__(self, model: HapticPOMDP, batch_size: int):
        super().__init__(batch_size)
        self.model = model
        self.state = RecognitionState()
        self.std: torch.Tensor | None = None
        self.prev: torch.Tensor | None = None

    def reset(self) -> None:
        """Start every episode anew."""
        super().reset()
        self.state, self.std, self.prev = RecognitionState(), None, None

    @torch.no_grad()
    def step(self, obs, prev_action):
        """``mu_t`` of ``q(s_t | o_<=t, a_<=t)``, ``[B, S]``."""
        o = self.model.obs_tensor(obs).reshape(self.batch_size, 1, -1)
        prev = torch.zeros_like(o) if self.prev is None else self.prev
        self.prev = o
        a = self.model.embed_actions(prev_action).reshape(self.batch_size, 1, -1)
        mean, self.std, self.state = self.model.recognition(self.model.recognition_inputs(o, prev), a, self.state)
        self.std = self.std[:, 0]
        self.t += 1
        return mean[:, 0]
