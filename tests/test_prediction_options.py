"""The prediction helpers of ours (issue 11): each an option, off by default, doing what it says."""

import dataclasses

import pytest
import torch

import haptic_click as hc
from haptic_click.models import LastFramePredictor
from haptic_click.models.base import future_actions
from haptic_click.models.generative import ObservationModel


def _batch(b=3, t=9, d=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "obs": torch.randn(b, t, d, generator=g),
        "actions": torch.randint(0, 3, (b, t), generator=g),
        "rewards": torch.randint(-1, 2, (b, t), generator=g),
        "mask": torch.ones(b, t, dtype=torch.bool),
    }


def _model(**kw):
    base = dict(latent_dim=4, hidden_dim=8, observation_mode="delta", identity_init_transition=True, seed=1)
    return hc.HapticPOMDP(5, 3, **{**base, **kw})


def test_defaults_leave_the_model_and_its_config_as_they_were():
    m = _model()
    assert "decoder_reads_frame" not in m.config and "persistence_init" not in m.config
    assert m.observation.context_dim == 0
    assert hc.ELBOConfig().loss_options(0).kl_balance == 0 and hc.ELBOConfig().overshooting_target == "step"


def test_persistence_init_predicts_the_last_frame_untrained():
    batch = _batch()
    m = _model(persistence_init=True, decoder_reads_frame=True)
    last = LastFramePredictor(5, 3).predict(batch["obs"], batch["actions"], (1, 5))
    pred = m.predict(batch["obs"], batch["actions"], (1, 5))
    for h in (1, 5):
        assert torch.equal(pred[h], last[h])
    with pytest.raises(ValueError, match="delta"):
        hc.HapticPOMDP(5, 3, persistence_init=True)


def test_decoder_reads_its_own_previous_prediction_in_rollouts():
    batch = _batch()
    m = _model(decoder_reads_frame=True)
    pred = m.predict(batch["obs"], batch["actions"], (1, 3))
    with torch.no_grad():
        mu, _ = m.encode(batch["obs"], batch["actions"])
        b, t, s = mu.shape
        z, frame = mu.reshape(b * t, s), batch["obs"].reshape(b * t, -1)
        ahead = future_actions(batch["actions"], 3).flatten(0, 1)
        for k in range(3):
            z = m.step(z, ahead[:, k])
            frame = frame + m.observation(z, frame)[0]
            if k == 0:
                assert torch.allclose(pred[1].reshape(b * t, -1), frame)
    assert torch.allclose(pred[3].reshape(b * t, -1), frame)
    with pytest.raises(ValueError, match="context"):
        m.observation(z)


def test_decoder_reading_frames_refuses_step_overshooting():
    m = _model(decoder_reads_frame=True)
    with pytest.raises(ValueError, match="frame"):
        m.loss(_batch(), torch.Generator().manual_seed(0), hc.ELBOConfig(overshooting=2).loss_options(0))
    loss, _ = m.loss(
        _batch(),
        torch.Generator().manual_seed(0),
        hc.ELBOConfig(overshooting=2, overshooting_target="frame").loss_options(0),
    )
    assert torch.isfinite(loss)


def _transition_grad(m, cfg):
    m.zero_grad()
    loss, _ = m.loss(_batch(), torch.Generator().manual_seed(0), cfg.loss_options(0))
    loss.backward()
    return sum(float(p.grad.abs().sum()) for p in m.transition.parameters() if p.grad is not None)


def test_kl_balance_trains_the_prior_under_free_nats_and_keeps_the_value():
    m = _model()
    assert _transition_grad(m, hc.ELBOConfig(free_nats=1e4)) == 0.0  # every step under the threshold
    assert _transition_grad(m, hc.ELBOConfig(free_nats=1e4, kl_balance=0.8)) > 0.0
    g = torch.Generator
    plain = m.elbo(_batch(), g().manual_seed(0), hc.ELBOConfig().loss_options(0))["objective"]
    balanced = m.elbo(_batch(), g().manual_seed(0), hc.ELBOConfig(kl_balance=0.5).loss_options(0))["objective"]
    assert torch.allclose(plain, balanced)  # without free nats the value is the ELBO's; only gradients differ


@pytest.mark.parametrize("loss_kind", ["gaussian", "l2", "l2_flat"])
def test_frame_overshooting_scores_the_frames_predict_gives(loss_kind):
    """With zero noise the k-step frames of the loss are `predict`'s, variances summed over steps."""
    from haptic_click.models.gaussian import gaussian_log_prob

    batch = _batch(b=2, t=6)
    m = _model(decoder_reads_frame=True)
    cfg = hc.ELBOConfig(overshooting=2, overshooting_target="frame", overshooting_loss=loss_kind)
    with torch.no_grad():
        got = m.elbo(batch, options=cfg.loss_options(0), noise=torch.zeros(2, 6, 4))["overshoot_loglik"]
        obs, acts = batch["obs"], batch["actions"]
        pred = m.predict(obs, acts, (1, 2))
        z, _ = m.encode(obs, acts)
        frame, var, want = obs, 0.0, torch.zeros(2)
        for k in (1, 2):
            z = m.transition(z, m.embed_actions(torch.cat([acts[:, k:], acts[:, -1:].expand(2, k)], 1)))[0]
            mean, std = m.observation(z, frame)
            frame, var = frame + mean, var + std**2
            assert torch.allclose(frame[:, : 6 - k], pred[k][:, : 6 - k], atol=1e-5)
            target = obs[:, k:]
            if loss_kind in ("l2", "l2_flat"):
                err = torch.linalg.vector_norm(target - frame[:, : 6 - k], dim=-1)
                inv_rms = (5 / var[:, : 6 - k].sum(-1)).sqrt()
                if loss_kind == "l2_flat":  # one unit for the batch: the mean over its valid starts
                    inv_rms = inv_rms.mean()
                ll = -err * inv_rms * 5**0.5
            else:
                ll = gaussian_log_prob(target, frame[:, : 6 - k], var[:, : 6 - k].sqrt())
            want += ll.sum(1)
    assert torch.allclose(got, want / 2, rtol=1e-4)


def test_sampled_overshooting_starts_estimate_the_full_sum_without_bias():
    """Every start kept gives the full term exactly; n < T random starts, scaled by T / n, average to it."""
    batch = _batch(b=2, t=8)
    batch["mask"][1, 6:] = False  # a shorter sequence: its padded starts count as nothing
    m = _model(decoder_reads_frame=True)
    noise = torch.zeros(2, 8, 4)

    def term(starts, generator=None):
        cfg = hc.ELBOConfig(
            overshooting=3, overshooting_target="frame", overshooting_loss="l2", overshooting_starts=starts
        )
        return m.elbo(batch, generator, cfg.loss_options(0), noise=noise)["overshoot_loglik"]

    with torch.no_grad():
        full = term(None)
        assert torch.equal(term(8), full) and torch.equal(term(50), full)
        g = torch.Generator().manual_seed(3)
        draws = torch.stack([term(3, g) for _ in range(4000)])
    assert not torch.allclose(draws[0], draws[1])  # the starts are drawn anew each call
    assert torch.allclose(draws.mean(0), full, rtol=0.03)


def test_overshooting_from_the_mean_scores_predicts_frames_whatever_the_sample():
    """From the mean the k-step term is that of zero noise (`predict`'s rollout) for any noise; the
    default starts from the sample the one-step terms read, so its term moves with the noise."""
    batch = _batch(b=2, t=6)
    m = _model(decoder_reads_frame=True)
    noisy = torch.randn(2, 6, 4, generator=torch.Generator().manual_seed(5))

    def term(start, noise):
        cfg = hc.ELBOConfig(
            overshooting=3, overshooting_target="frame", overshooting_loss="l2", overshooting_from=start
        )
        out = m.elbo(batch, options=cfg.loss_options(0), noise=noise)
        return out["overshoot_loglik"], out["obs_loglik"]

    with torch.no_grad():
        exact, _ = term("sample", torch.zeros(2, 6, 4))
        from_mean, obs_mean = term("mean", noisy)
        from_sample, obs_sample = term("sample", noisy)
    assert torch.equal(from_mean, exact)
    assert not torch.allclose(from_sample, exact)
    assert torch.equal(obs_mean, obs_sample)  # the one-step terms still read the sample
    step = hc.ELBOConfig(overshooting=2, overshooting_from="mean").loss_options(0)
    with torch.no_grad():
        a = _model().elbo(batch, options=step, noise=noisy)["overshoot_loglik"]
        b = _model().elbo(batch, options=step, noise=torch.zeros(2, 6, 4))["overshoot_loglik"]
    assert torch.equal(a, b)  # the "step" target too


def test_new_settings_are_validated():
    for bad in (
        dict(overshooting_from="samples"),
        dict(overshooting_starts=0, overshooting_target="frame"),
        dict(overshooting_starts=4),  # the "step" target would ignore it
        dict(overshooting_target="frames"),
        dict(overshooting_loss="l1"),
        dict(kl_balance=1.0),
        dict(kl_balance=-0.1),
    ):
        with pytest.raises(ValueError):
            dataclasses.replace(hc.ELBOConfig(), **bad).validate()
    with pytest.raises(ValueError, match="context"):
        ObservationModel(4, 5, 8, context_dim=5)(torch.zeros(1, 4))


def test_laplace_decoder_scores_the_median_and_round_trips():
    """The Laplace density prefers the median of a change most steps do not have; the option is saved."""
    from haptic_click.models.gaussian import laplace_log_prob

    x = torch.tensor([[0.0], [0.0], [0.0], [3.0]])  # three plateaus, one sensor update
    scale = torch.ones(4, 1)
    at_median = laplace_log_prob(x, torch.zeros(4, 1), scale).sum()
    at_mean = laplace_log_prob(x, torch.full((4, 1), 0.75), scale).sum()
    assert at_median > at_mean
    assert torch.allclose(
        laplace_log_prob(x, torch.zeros(4, 1), scale), torch.distributions.Laplace(0.0, 1.0).log_prob(x).sum(-1)
    )
    m = _model(observation_noise="laplace")
    assert m.config["observation_noise"] == "laplace" and "observation_noise" not in _model().config
    again = hc.HapticPOMDP(**m.config)
    assert again.observation.noise == "laplace"
    loss, _ = m.loss(_batch(), torch.Generator().manual_seed(0))
    assert torch.isfinite(loss)
    with pytest.raises(ValueError, match="noise"):
        _model(observation_noise="cauchy")


def test_change_gate_can_say_no_change_with_one_output():
    m = _model(change_gate=True, decoder_reads_frame=True)
    assert m.config["change_gate"] is True and hc.HapticPOMDP(**m.config).observation.gate
    batch = _batch()
    with torch.no_grad():
        assert not torch.allclose(m.predict(batch["obs"], batch["actions"], (1,))[1], batch["obs"])
        m.observation.net[-1].bias[-1] = -1e4  # the gate's logit: closed
        pred = m.predict(batch["obs"], batch["actions"], (1, 3))
    for h in (1, 3):
        assert torch.equal(pred[h], batch["obs"])  # persistence, whatever the other outputs say
    with pytest.raises(ValueError, match="delta"):
        hc.HapticPOMDP(5, 3, change_gate=True)
