"""The ELBO of the deep POMDP (paper §III-B) as a pure function of its factors.

`sequence_elbo` takes the filtered posterior, the explicit noise and the factors as
callables, so it is tested against a Kalman-filter oracle without any network;
`ELBOOptions` holds the training-time switches (free nats, KL balancing,
overshooting) whose defaults give the plain objective.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch

from .base import LossOptions
from .gaussian import gaussian_kl, gaussian_log_prob, kl_to_standard_normal, standard_normal

GaussianFn = Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
LogProbFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
DecoderFn = Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]

OVERSHOOT_TARGETS = ("step", "frame")
OVERSHOOT_LOSSES = ("gaussian", "l2", "l2_flat")
OVERSHOOT_FROM = ("sample", "mean")


@dataclasses.dataclass(frozen=True)
class ELBOOptions(LossOptions):
    """`LossOptions` plus the ELBO-only switches; every default gives the plain objective."""

    kl_balance: float = 0.0
    """KL balancing ``alpha`` in [0, 1): the transition KL is split into ``alpha * KL(sg(q) || p)``
    (trains the prior towards the posterior, never clamped by free nats) and ``(1 - alpha) *
    max(free_nats, KL(q || sg(p)))`` (regularises the posterior); 0 = off (one KL term)."""
    overshoot_target: str = "step"
    """What the k-step overshooting term scores: ``"step"`` the observation term of step
    ``t + k`` (for the delta decoder: the change ``o_{t+k} - o_{t+k-1}``), ``"frame"`` the
    frame ``o_{t+k}`` the rollout predicts (delta decoder: ``o_t`` plus the decoded changes,
    variances added), the quantity multi-step prediction is scored on."""
    overshoot_loss: str = "gaussian"
    """How a ``"frame"`` target is scored: ``"gaussian"`` its log-density, ``"l2"``
    ``-sqrt(D) ||o_{t+k} - o_hat_{t+k}||_2 / sigma_k`` (``sigma_k`` the rms predicted std,
    without gradient): the L2 error Table I reports, whose minimiser is the conditional
    spatial median, so a change that comes on few steps (a sensor that holds its value
    between updates) is predicted as none, as persistence does, not spread as a mean;
    ``"l2_flat"`` the same error in units of the batch's mean ``1 / sigma_k`` (over its valid
    starts), so every start weighs the same, as in Table I's mean, where ``"l2"`` weighs down
    the starts whose future the model deems uncertain."""
    overshoot_starts: int | None = None
    """Roll the ``"frame"`` overshooting out from this many start times per sequence, drawn
    uniformly without replacement each batch, and scale the sum by ``T / n`` (an unbiased
    estimate of the sum over every start at ``n / T`` of its cost); ``None`` = every start."""
    overshoot_from: str = "sample"
    """Where the k-step rollouts start: ``"sample"`` the reparameterised posterior sample
    ``s_t`` the one-step terms read (the overshooting of PlaNet), ``"mean"`` the filtered
    posterior mean, the state `predict` rolls out. A rollout trained from samples learns
    ``E[o_{t+k} | s_t]`` for a noisy ``s_t``, which shrinks towards the average change as the
    posterior widens; from the mean it learns the forecast `predict` makes."""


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
    decoder: DecoderFn | None = None,
    frames: torch.Tensor | None = None,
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
        options: KL weight, free nats, overshooting (`LossOptions`) and, with `ELBOOptions`,
            KL balancing and the overshooting target; ``None`` = plain ELBO.
        decoder: ``(s_t, o_hat_{t-1}) -> (mean, std)`` of the decoder, ``[..., D]`` each, given
            the state and the (predicted) previous frame (needed by ``overshoot_target="frame"``).
        frames: ``[B, T, D]`` the frames themselves when ``obs`` holds their changes (delta
            decoder; needed by ``overshoot_target="frame"``); ``None`` = ``obs``.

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

    target = getattr(opts, "overshoot_target", "step")
    starts = q_mean if getattr(opts, "overshoot_from", "sample") == "mean" else states
    if target == "frame":
        if decoder is None:
            raise ValueError("overshoot_target='frame' needs the decoder")
        overshoot = overshoot_frames(
            starts,
            obs if frames is None else frames,
            frames is not None,
            action_onehot,
            mask,
            transition,
            decoder,
            opts,
            generator,
        )
    else:
        overshoot = _overshoot_loglik(starts, obs, action_onehot, mask, transition, obs_log_prob, opts)
    kl_trans = kl_steps.sum(1)
    elbo = obs_ll + rew_ll - kl_init - kl_trans

    alpha = float(getattr(opts, "kl_balance", 0.0))
    free = float(opts.free_nats)
    kl_pen = kl_init.clamp(min=free) if free > 0 else kl_init
    if alpha > 0:  # prior side: the transition learns the posterior; posterior side: clamped
        prior_side = gaussian_kl(q_mean[:, 1:].detach(), q_std[:, 1:].detach(), p_mean, p_std)
        post_side = gaussian_kl(q_mean[:, 1:], q_std[:, 1:], p_mean.detach(), p_std.detach())
        steps = alpha * prior_side + (1 - alpha) * (post_side.clamp(min=free) if free > 0 else post_side)
        kl_pen = kl_pen + torch.where(mask[:, 1:], steps, zero).sum(1)
    elif free > 0:
        kl_pen = kl_pen + torch.where(mask[:, 1:], kl_steps.clamp(min=free), zero).sum(1)
    else:
        kl_pen = kl_pen + kl_trans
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


def overshoot_frames(states, frames, is_delta, action_onehot, mask, transition, decoder, opts, generator=None):
    """Multi-step loss on the frames: ``mean_{k=1..K} log N(o_{t+k}; o_hat_{t+k}, var_{t+k})``.

    ``o_hat_{t+k}`` is what `predict` gives from ``s_t``: the decoded frame of ``f_mu^k(s_t)``,
    or (delta decoder) ``o_t`` plus the decoded changes of ``f_mu^1..k(s_t)``, whose
    variances add; the decoder reads ``o_hat_{t+k-1}`` (``o_t`` first). The stds enter without
    gradient: this term trains the predicted means, and the decoder cannot escape it by
    widening its std (measured: with the gradient it doubles ``g_sigma`` and stops predicting
    any change). Summed over valid ``t`` (or estimated from ``opts.overshoot_starts`` random
    starts per sequence, drawn with ``generator``); ``[B]``.
    """
    b, t, d = frames.shape
    horizon = int(opts.overshoot_horizon)
    if horizon < 1:
        return states.new_zeros(b)
    a_pad = torch.cat([action_onehot, action_onehot[:, -1:].expand(b, horizon, -1)], 1)
    o_pad = torch.cat([frames, frames.new_zeros(b, horizon, d)], 1)
    m_pad = torch.cat([mask, mask.new_zeros(b, horizon)], 1)
    starts, scale = _starts(b, t, getattr(opts, "overshoot_starts", None), generator, states.device)

    def at(x, k):  # x[:, t + k] for every start t kept
        if starts is None:
            return x[:, k : k + t]
        return x.gather(1, (starts + k).unsqueeze(-1).expand(-1, -1, x.shape[-1]))

    z, total = at(states, 0), states.new_zeros(b)
    frame, var = at(frames, 0), frames.new_zeros(())
    for k in range(1, min(horizon, t - 1) + 1):  # later k have no target in this batch
        z = transition(z, at(a_pad, k))[0]
        mean, std = decoder(z, frame)
        std = std.detach()
        if is_delta:
            frame, var = frame + mean, var + std * std
        else:
            frame, var = mean, std * std
        target = at(o_pad, k)
        valid = at(m_pad.unsqueeze(-1), k).squeeze(-1)
        loss = getattr(opts, "overshoot_loss", "gaussian")
        if loss in ("l2", "l2_flat"):
            err = torch.linalg.vector_norm(target - frame, dim=-1)
            inv_rms = (d / var.expand_as(frame).sum(-1)).sqrt()  # 1 / the rms predicted std of each start
            if loss == "l2_flat":  # one scale for the batch: every start weighs the same, as in Table I
                inv_rms = inv_rms[valid].mean() if bool(valid.any()) else inv_rms.new_ones(())
            ll = -err * inv_rms * d**0.5
        else:
            ll = gaussian_log_prob(target, frame, var.sqrt())
        total = total + torch.where(valid, ll, ll.new_zeros(())).sum(1)
    return total * scale / horizon


def _starts(b, t, n, generator, device):
    """``n`` distinct start times per row, uniform (``[B, n]``), and the scale ``t / n`` of their
    sum; ``(None, 1.0)`` for every start."""
    if n is None or n >= t:
        return None, 1.0
    keys = torch.rand(b, t, generator=generator, device=device)
    return keys.argsort(dim=1)[:, :n], t / n
