"""The deterministic memory in ours' prior (`HapticPOMDP(memory_dim=M)`, `PriorMemory`).

Each piece against its own definition: the sequence and the cell of the one GRU, the online
filter against `features`, `predict` against a hand rollout of `step`, the ELBO's KL against a
hand computation of the prior with the memory run over the samples, the multi-step loss
against `predict`'s frames, and the whole through Q-learning, a policy and a checkpoint.
"""

import numpy as np
import pytest
import torch

import haptic_click as hc
from haptic_click.control.policy import LatentQPolicy
from haptic_click.learn.qlearn import QConfig, train_q
from haptic_click.models.gaussian import gaussian_kl
from haptic_click.models.memory import PriorMemory
from haptic_click.store.checkpoint import load_checkpoint, save_checkpoint

D, A, S, M = 5, 3, 4, 6


def _batch(b=3, t=9, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "obs": torch.randn(b, t, D, generator=g),
        "actions": torch.randint(0, A, (b, t), generator=g),
        "rewards": torch.randint(-1, 2, (b, t), generator=g),
        "mask": torch.ones(b, t, dtype=torch.bool),
    }


def _model(**kw):
    base = dict(
        latent_dim=S,
        hidden_dim=8,
        observation_mode="delta",
        identity_init_transition=True,
        decoder_reads_frame=True,
        memory_dim=M,
        seed=1,
    )
    return hc.HapticPOMDP(D, A, **{**base, **kw}).eval()


def test_the_memorys_sequence_is_its_cell_step_by_step_from_zero():
    mem = PriorMemory(S, A, M)
    s, a = torch.randn(2, 7, S), torch.randn(2, 7, A)
    with torch.no_grad():
        seq = mem.sequence(s, a)
        h = torch.zeros(2, M)
        assert torch.equal(seq[:, 0], h)
        for t in range(1, 7):
            h = mem.advance(s[:, t - 1], a[:, t], h)
            torch.testing.assert_close(seq[:, t], h, rtol=1e-5, atol=1e-6)
    assert mem.sequence(s[:, :1], a[:, :1]).shape == (2, 1, M)


def test_features_carry_the_memory_and_the_online_filter_gives_the_same():
    batch = _batch(t=10)
    m = _model()
    assert m.feature_dim == S + M and m.latent_dim == S
    obs, acts = batch["obs"], batch["actions"]
    with torch.no_grad():
        feats = m.features(obs, acts)
        mean, _ = m.encode(obs, acts)
        assert torch.equal(feats[..., :S], mean)
        assert torch.allclose(feats[..., S:], m.memory.sequence(mean, m.embed_actions(acts)))
        filt = m.filter(3)
        online = torch.stack([filt.step(obs[:, t], acts[:, t]) for t in range(10)], 1)
        later = acts.clone()
        later[:, 6:] = (later[:, 6:] + 1) % A
        moved = m.features(obs, later)
    torch.testing.assert_close(online, feats, rtol=1e-5, atol=1e-5)
    assert torch.equal(moved[:, :6], feats[:, :6])  # causal: h_t reads a_<=t only
    filt.reset()
    with torch.no_grad():
        again = filt.step(obs[:, 0], acts[:, 0])
    torch.testing.assert_close(again, feats[:, 0], rtol=1e-5, atol=1e-5)


def test_predict_is_the_hand_rollout_of_step_and_decode():
    batch = _batch(t=8)
    m = _model()
    obs, acts = batch["obs"], batch["actions"]
    with torch.no_grad():
        pred = m.predict(obs, acts, (1, 3))
        z, frame = m.features(obs, acts), obs
        for k in (1, 2, 3):
            nxt = torch.cat([acts[:, k:], acts[:, -1:].expand(3, k)], 1)
            s, h = z.split([S, M], -1)
            h = m.memory.advance(s, m.embed_actions(nxt), h)
            s = m.transition(s, torch.cat([m.embed_actions(nxt), h], -1))[0]
            z = torch.cat([s, h], -1)
            frame = frame + m.observation(s, frame)[0]
            if k in (1, 3):
                torch.testing.assert_close(pred[k], frame, rtol=1e-5, atol=1e-5)
        stepped = m.step(m.features(obs, acts)[:, 0], acts[:, 1])
    assert stepped.shape == (3, S + M)


def test_the_elbos_prior_reads_the_memory_run_over_the_samples():
    batch = _batch()
    m = _model()
    noise = torch.randn(3, 9, S, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        got = m.elbo(batch, noise=noise)
        a1h = m.embed_actions(batch["actions"])
        from haptic_click.models.pomdp import previous_frames

        obs = batch["obs"]
        q_mean, q_std, _ = m.recognition(m.recognition_inputs(obs, previous_frames(obs)), a1h)
        states = q_mean + q_std * noise
        h = m.memory.sequence(states, a1h)
        p_mean, p_std = m.transition(states[:, :-1], torch.cat([a1h[:, 1:], h[:, 1:]], -1))
        want = gaussian_kl(q_mean[:, 1:], q_std[:, 1:], p_mean, p_std).sum(1)
    torch.testing.assert_close(got["kl_transition"], want, rtol=1e-5, atol=1e-5)
    assert torch.equal(got["objective"], got["elbo"])  # no options: the plain ELBO


def test_the_multi_step_loss_scores_the_frames_predict_gives():
    """From the mean (or with zero noise) the k-step frames of the loss are `predict`'s."""
    batch = _batch(b=2, t=6)
    m = _model()
    cfg = hc.ELBOConfig(overshooting=2, overshooting_target="frame", overshooting_loss="l2")
    with torch.no_grad():
        got = m.elbo(batch, options=cfg.loss_options(0), noise=torch.zeros(2, 6, S))
        obs, acts = batch["obs"], batch["actions"]
        pred = m.predict(obs, acts, (1, 2))
        z, frame, var, want = m.features(obs, acts), obs, 0.0, torch.zeros(2)
        for k in (1, 2):
            z = m.step(z, torch.cat([acts[:, k:], acts[:, -1:].expand(2, k)], 1))
            mean, std = m.observation(z[..., :S], frame)
            frame, var = frame + mean, var + std**2
            assert torch.allclose(frame[:, : 6 - k], pred[k][:, : 6 - k], atol=1e-5)
            err = torch.linalg.vector_norm(obs[:, k:] - frame[:, : 6 - k], dim=-1)
            want += (-err * (D / var[:, : 6 - k].sum(-1)).sqrt() * D**0.5).sum(1)
    torch.testing.assert_close(got["overshoot_loglik"], want / 2, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(got["objective"] - got["elbo"], cfg.overshooting_weight * want / 2, rtol=1e-4, atol=1e-3)
    step = hc.ELBOConfig(overshooting=2, overshooting_target="step")
    with pytest.raises(ValueError, match="frame"):
        _model(decoder_reads_frame=False).elbo(batch, options=step.loss_options(0))


@pytest.mark.parametrize("bad", [-1, 2.5, True, "8"])
def test_bad_memory_widths_are_refused(bad):
    with pytest.raises(ValueError, match="memory_dim"):
        hc.HapticPOMDP(D, A, memory_dim=bad)


def test_a_memory_model_trains_learns_a_q_network_acts_and_round_trips(tmp_path):
    rng = np.random.default_rng(0)
    lengths = [9, 7, 8, 6]
    obs = [rng.normal(size=(n, D)).astype(np.float32) for n in lengths]
    acts = [np.r_[np.zeros(2, int), np.ones(n - 3, int), 2] for n in lengths]
    rew = [np.r_[np.zeros(n - 1, int), r] for n, r in zip(lengths, [1, -1, 1, -1])]
    data = hc.HapticDataset.from_arrays(obs, acts, rew, success=np.array([True, False, True, False]), n_actions=A)
    m = _model().train()
    cfg = hc.ELBOConfig(epochs=2, batch_size=2, overshooting=2, overshooting_target="frame", overshooting_loss="l2")
    hist = hc.train_elbo(m, data, data, cfg, progress=False)
    assert np.isfinite(hist["val"]["loss"]).all()
    q, _ = train_q(m, data, config=QConfig(iterations=3, batch_size=8, imagined_reward="model"), progress=False)
    assert q.feature_dim == S + M
    policy = LatentQPolicy(m, q, hold_steps=1)
    policy.reset(2)
    for _ in range(3):
        assert policy.act(np.zeros((2, D), np.float32)).shape == (2,)
    back = load_checkpoint(save_checkpoint(m, tmp_path / "ours.pt"))
    assert back.config["memory_dim"] == M
    with torch.no_grad():
        assert torch.equal(back.features(data.obs, data.actions), m.eval().features(data.obs, data.actions))
    assert "memory_dim" not in hc.HapticPOMDP(D, A).config


def test_a_q_network_that_reads_the_latent_ignores_the_memory_and_round_trips(tmp_path):
    from haptic_click.models.qnetwork import QEnsemble, QNetwork, stacked_values
    from haptic_click.store.checkpoint import load_q, save_q

    g = torch.Generator().manual_seed(0)
    s = torch.randn(7, S + M, generator=g)
    other = s.clone()
    other[:, S:] = torch.randn(7, M, generator=g)
    ens = QEnsemble(S + M, A, 8, size=2, reads=S)
    for q in (QNetwork(S + M, A, 8, reads=S), ens):
        assert torch.equal(q(s), q(other))
        assert q.config["reads"] == S
        back = load_q(save_q(q, tmp_path / f"{type(q).__name__}.pt"))
        assert torch.equal(back(s), q(s))
    pairs = torch.stack([s, other])
    assert torch.allclose(stacked_values(ens.networks, pairs), ens.each(s), atol=1e-6)
    assert "reads" not in QNetwork(S + M, A, 8).config
    with pytest.raises(ValueError, match="reads"):
        QNetwork(S + M, A, 8, reads=S + M + 1)


def test_q_learning_on_the_latent_leaves_out_the_memory_and_only_it():
    rng = np.random.default_rng(1)
    lengths = [8, 7]
    obs = [rng.normal(size=(n, D)).astype(np.float32) for n in lengths]
    acts = [np.r_[np.zeros(2, int), np.ones(n - 3, int), 2] for n in lengths]
    rew = [np.r_[np.zeros(n - 1, int), r] for n, r in zip(lengths, [1, -1])]
    data = hc.HapticDataset.from_arrays(obs, acts, rew, success=np.array([True, False]), n_actions=A)
    cfg = QConfig(iterations=2, batch_size=8, reads="latent")
    q, _ = train_q(_model(), data, config=cfg, progress=False)
    assert (q.feature_dim, q.reads) == (S + M, S)
    plain, _ = train_q(_model(memory_dim=0), data, config=cfg, progress=False)
    assert (plain.feature_dim, plain.reads) == (S, None)
    lstm = hc.LSTMPredictor(D, A, hidden_dim=8)
    assert train_q(lstm, data, config=cfg, progress=False)[0].reads is None
    with pytest.raises(ValueError, match="QConfig.reads"):
        QConfig(reads="memory").validate()
