"""The deep variational POMDP of the paper (§III): generative model + recognition net.

``p(o, r, s | a) = p(s_1) prod_t p(s_t | s_{t-1}, a_t) p(o_t | s_t) p(r_t | s_t)``
with ``q(s_t | o_<=t, a_<=t)`` from `RecognitionNet`,
trained on the ELBO of `sequence_elbo` (`models.elbo`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

from .base import Batch, LossOptions, OnlineFilter, action_config, batch_mask, check_sizes, seeded_init
from .elbo import OVERSHOOT_LOSSES, OVERSHOOT_TARGETS, ELBOOptions, overshoot_frames, sequence_elbo
from .gaussian import standard_normal
from .generative import ObservationModel, RewardModel, TransitionModel
from .latent_gaussian import LatentGaussianModel, sample_or_mean
from .memory import PriorMemory
from .recognition import RecognitionNet, RecognitionState

__all__ = [
    "ELBOOptions",
    "HapticPOMDP",
    "OVERSHOOT_LOSSES",
    "OVERSHOOT_TARGETS",
    "POMDPFilter",
    "previous_frames",
    "sequence_elbo",
]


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
        decoder_reads_frame: the observation model also reads the previous frame,
            ``p(o_t | s_t, o_{t-1})`` (``o_{-1} = 0``): the state then carries what the frame
            does not say (phase, velocity, the click) and the decoder the level-dependent part
            of the change; a rollout hands it its own previous prediction. Off = the paper's
            ``p(o_t | s_t)``. Overshooting with it must score frames (``overshoot_target="frame"``).
        persistence_init: with ``observation_mode="delta"``, the decoder's mean starts at 0
            (its last layer zero-initialised), so the untrained model predicts "no change" and
            learns only the changes it can explain; off = the default initialisation.
        observation_noise: ``"gaussian"`` (the paper) or ``"laplace"`` (`ObservationModel`'s
            ``noise``: the decoder's mean is a conditional median, the L2 error's choice when
            most steps do not change).
        change_gate: with ``observation_mode="delta"``, the decoded change is scaled by a learned
            gate in (0, 1) per frame (`ObservationModel`'s ``gate``): "no change" is one output
            driven to 0, not ``D`` outputs held at 0; off = the plain decoder.
        recognition_reads_actions: the recognition's observation LSTM also reads the actions
            (`RecognitionNet`'s ``obs_reads_actions``); off = the paper's two separate LSTMs.
        memory_dim: width ``M`` of a deterministic memory in the prior (`PriorMemory`,
            ``h_t = GRU(h_{t-1}, [s_{t-1}, a_t])``) that the transition reads,
            ``p(s_t | s_{t-1}, a_t, h_t)``; the features are then ``[s_t, h_t]``
            (``F = S + M``) and the multi-step loss must score frames. 0 = the paper's prior.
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
        decoder_reads_frame: bool = False,
        persistence_init: bool = False,
        observation_noise: str = "gaussian",
        change_gate: bool = False,
        recognition_reads_actions: bool = False,
        memory_dim: int = 0,
    ):
        super().__init__()
        check_sizes(
            "HapticPOMDP",
            obs_dim=obs_dim,
            n_actions=n_actions,
            latent_dim=latent_dim,
            hidden_dim=hidden_dim,
            action_hidden_dim=action_hidden_dim,
            n_reward_classes=n_reward_classes,
        )
        if observation_mode not in ("absolute", "delta"):
            raise ValueError(f"observation_mode must be 'absolute' or 'delta', got {observation_mode!r}")
        if persistence_init and observation_mode != "delta":
            raise ValueError("persistence_init needs observation_mode='delta' (a decoder of the frame's change)")
        if isinstance(memory_dim, bool) or not isinstance(memory_dim, int) or memory_dim < 0:
            raise ValueError(f"HapticPOMDP: memory_dim must be an integer >= 0, got {memory_dim!r}")
        if change_gate and observation_mode != "delta":
            raise ValueError("change_gate needs observation_mode='delta' (a decoder of the frame's change)")
        self.observation_mode = str(observation_mode)
        self.recognition_change = bool(recognition_change)
        self.decoder_reads_frame = bool(decoder_reads_frame)
        self._config = dict(
            obs_dim=int(obs_dim), n_actions=int(n_actions), latent_dim=int(latent_dim),
            hidden_dim=int(hidden_dim), action_hidden_dim=int(action_hidden_dim),
            reward_head=str(reward_head), n_reward_classes=int(n_reward_classes),
            std_floor=float(std_floor), identity_init_transition=bool(identity_init_transition),
            observation_mode=str(observation_mode), recognition_change=bool(recognition_change),
            seed=int(seed), **action_config(continuous_actions),
        )  # fmt: skip
        for key, on in (("decoder_reads_frame", decoder_reads_frame), ("persistence_init", persistence_init)):
            if on:  # only when on: the configs of earlier models stay as they were
                self._config[key] = True
        if change_gate:
            self._config["change_gate"] = True
        if recognition_reads_actions:
            self._config["recognition_reads_actions"] = True
        if memory_dim:
            self._config["memory_dim"] = int(memory_dim)
        if observation_noise != "gaussian":
            self._config["observation_noise"] = str(observation_noise)
        self.continuous_actions = bool(continuous_actions)
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        self.latent_dim = int(latent_dim)
        self.feature_dim = self.latent_dim + int(memory_dim)
        with seeded_init(seed):
            self.transition = TransitionModel(
                latent_dim, n_actions + memory_dim, hidden_dim, std_floor, identity_init_transition
            )
            self.observation = ObservationModel(
                latent_dim,
                obs_dim,
                hidden_dim,
                std_floor,
                context_dim=obs_dim if decoder_reads_frame else 0,
                zero_init_mean=bool(persistence_init),
                noise=observation_noise,
                gate=bool(change_gate),
            )
            self.reward = RewardModel(latent_dim, hidden_dim, reward_head, n_reward_classes, std_floor)
            self.recognition = RecognitionNet(
                obs_dim * (2 if recognition_change else 1),
                n_actions,
                latent_dim,
                hidden_dim,
                action_hidden_dim,
                std_floor,
                obs_reads_actions=bool(recognition_reads_actions),
            )
            self.memory = PriorMemory(latent_dim, n_actions, memory_dim) if memory_dim else None

    # -- inference ---------------------------------------------------------
    def recognition_inputs(self, obs: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
        """What the observation LSTM reads: ``o_t``, or ``[o_t, o_t - o_{t-1}]`` (`recognition_change`).

        Args:
            obs: ``[B, T, D]`` frames (``[B, D]`` for one step).
            prev: the frames one step earlier, of the same shape (zeros before the first).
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
        mean, std, _ = self.recognition(self.recognition_inputs(obs, previous_frames(obs)), self.embed_actions(actions))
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
        delta = self.observation_mode == "delta"
        prev = previous_frames(obs)
        target = obs - prev if delta else obs
        if self.decoder_reads_frame:
            if (
                options is not None
                and options.overshoot_horizon > 0
                and getattr(options, "overshoot_target", "step") != "frame"
            ):
                raise ValueError(
                    "decoder_reads_frame: overshooting must score frames "
                    "(overshooting_target='frame'); the step target would read recorded future frames"
                )
            obs_log_prob = lambda x, s: self.observation.log_prob(x, s, prev)  # noqa: E731
        else:
            obs_log_prob = self.observation.log_prob
        if self.memory is None:
            return sequence_elbo(
                q_mean, q_std, target, a1h, batch_mask(batch),
                self.transition, obs_log_prob,
                self.reward.log_prob, batch["rewards"], noise, generator, options,
                self.decode_dist, obs if delta else None,
            )  # fmt: skip
        return self._memory_elbo(batch, q_mean, q_std, obs, target, a1h, obs_log_prob, noise, generator, options)

    def _memory_elbo(self, batch, q_mean, q_std, obs, target, a1h, obs_log_prob, noise, generator, options):
        """`elbo` with the prior's memory: the memory runs over the posterior samples (the
        transition's prior of ``s_t`` reads ``h_t`` as part of its action), and the multi-step
        loss (`overshoot_frames`) rolls ``[s, h]`` forward by `step`'s mean."""
        opts = options or ELBOOptions()
        horizon = int(opts.overshoot_horizon)
        if horizon > 0 and getattr(opts, "overshoot_target", "step") != "frame":
            raise ValueError("memory_dim: overshooting must score frames (overshooting_target='frame')")
        if noise is None:
            noise = standard_normal(tuple(q_mean.shape), generator, q_mean)
        states = q_mean + q_std * noise
        memory = self.memory.sequence(states, a1h)
        mask = batch_mask(batch)
        delta = self.observation_mode == "delta"
        terms = sequence_elbo(
            q_mean, q_std, target, torch.cat([a1h, memory], dim=-1), mask,
            self.transition, obs_log_prob,
            self.reward.log_prob, batch["rewards"], noise, generator, dataclasses.replace(opts, overshoot_horizon=0),
            self.decode_dist, obs if delta else None,
        )  # fmt: skip
        if horizon > 0:
            if getattr(opts, "overshoot_from", "sample") == "mean":
                starts = torch.cat([q_mean, self.memory.sequence(q_mean, a1h)], dim=-1)
            else:
                starts = torch.cat([states, memory], dim=-1)
            rollout = lambda z, a: (self._advance(z, a, False, None), None)  # noqa: E731
            over = overshoot_frames(starts, obs, delta, a1h, mask, rollout, self.decode_dist, opts, generator)
            terms["overshoot_loglik"] = over
            terms["objective"] = terms["objective"] + opts.overshoot_weight * over
        return terms

    # -- the state with the prior's memory: [s_t, h_t] ----------------------------------
    def features(self, obs, actions, sample=False, generator=None):
        """The state's mean (or a reparameterised sample) at every step, ``[B, T, F]``; with
        `memory_dim`, beside the memory ``h_t`` run over the posterior means."""
        if self.memory is None:
            return super().features(obs, actions, sample, generator)
        return self.feature_sampler(obs, actions)(sample, generator)

    def feature_sampler(self, obs, actions):
        """Encodes once; every call draws from the same posterior (as `features` would)."""
        if self.memory is None:
            return super().feature_sampler(obs, actions)
        mean, std = self.encode(obs, actions)
        memory = self.memory.sequence(mean, self.embed_actions(actions))
        return lambda sample, generator: torch.cat([sample_or_mean(mean, std, sample, generator), memory], dim=-1)

    def step(self, feat, action, sample=False, generator=None):
        """``s_{t+1}`` from ``p(s_{t+1} | s_t, a_{t+1})`` (its mean, or a sample); with
        `memory_dim`, ``[s_{t+1}, h_{t+1}]`` from ``[s_t, h_t]``."""
        if self.memory is None:
            return super().step(feat, action, sample, generator)
        return self._advance(feat, self.embed_actions(action), sample, generator)

    def _advance(self, feat: torch.Tensor, action_onehot: torch.Tensor, sample: bool, generator) -> torch.Tensor:
        """`step` of ``[s_t, h_t]`` with an embedded action ``[..., A]``."""
        s, h = feat.split([self.latent_dim, self.memory.memory_dim], dim=-1)
        h = self.memory.advance(s, action_onehot, h)
        mean, std = self.transition(s, torch.cat([action_onehot, h], dim=-1))
        return torch.cat([sample_or_mean(mean, std, sample, generator), h], dim=-1)

    def decode(self, state: torch.Tensor, prev_frame: torch.Tensor | None = None) -> torch.Tensor:
        """Decoder mean of the state ``[..., F]`` (its ``s_t`` part); see `LatentGaussianModel.decode`."""
        return super().decode(state[..., : self.latent_dim], prev_frame)

    def decode_dist(self, state: torch.Tensor, prev_frame: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoder ``(mean, std)`` of ``s_t`` given the (predicted) previous frame (read only
        with `decoder_reads_frame`), ``[..., D]`` each."""
        return self.observation(state[..., : self.latent_dim], prev_frame if self.decoder_reads_frame else None)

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
        """``E[r | s]`` under the reward head, ``[..., F] -> [...]`` (it reads ``s_t``)."""
        return self.reward.expected(state[..., : self.latent_dim])

    def filter(self, batch_size: int) -> POMDPFilter:
        """Online recognition filter (see `POMDPFilter`)."""
        return POMDPFilter(self, batch_size)


def previous_frames(obs: torch.Tensor) -> torch.Tensor:
    """``o_{t-1}`` for every step of ``[B, T, D]`` frames (zeros before the first)."""
    return torch.cat([torch.zeros_like(obs[:, :1]), obs[:, :-1]], dim=1)


class POMDPFilter(OnlineFilter):
    """Online ``q(s_t | o_<=t, a_<=t)``: carries both LSTM states; returns the mean (with
    `memory_dim`, beside the prior's memory run over the means, as `features`).

    After each `step`, ``self.std`` holds the posterior std ``[B, S]``.
    """

    def __init__(self, model: HapticPOMDP, batch_size: int):
        super().__init__(batch_size)
        self.model = model
        self.state = RecognitionState()
        self.std: torch.Tensor | None = None
        self.prev: torch.Tensor | None = None
        self.memory: torch.Tensor | None = None
        self.prev_mean: torch.Tensor | None = None

    def reset(self) -> None:
        """Start every episode anew."""
        super().reset()
        self.state, self.std, self.prev = RecognitionState(), None, None
        self.memory, self.prev_mean = None, None

    @torch.no_grad()
    def step(self, obs, prev_action):
        """``mu_t`` of ``q(s_t | o_<=t, a_<=t)``, ``[B, S]``."""
        o = self.model.obs_tensor(obs).reshape(self.batch_size, -1)
        prev = torch.zeros_like(o) if self.prev is None else self.prev
        self.prev = o
        a = self.model.embed_actions(prev_action).reshape(self.batch_size, -1)
        mean, self.std, self.state = self.model.recognition.step(self.model.recognition_inputs(o, prev), a, self.state)
        self.t += 1
        if self.model.memory is None:
            return mean
        if self.prev_mean is None:  # h_1 = 0
            self.memory = mean.new_zeros(self.batch_size, self.model.memory.memory_dim)
        else:
            self.memory = self.model.memory.advance(self.prev_mean, a, self.memory)
        self.prev_mean = mean
        return torch.cat([mean, self.memory], dim=-1)
