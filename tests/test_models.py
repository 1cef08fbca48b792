"""Models: analytic terms against torch.distributions, a Kalman-filter oracle, interface."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.distributions import Categorical, Normal, kl_divergence

from haptic_click.models import ChancePredictor, HapticPOMDP, LossOptions, LSTMPredictor, NonRecurrent, sequence_elbo
from haptic_click.models.base import future_actions, one_hot
from haptic_click.models.gaussian import gaussian_kl, gaussian_log_prob, kl_to_standard_normal, standard_normal
from haptic_click.models.generative import RewardModel

D, A = 6, 3


def make_batch(b=4, t=12, d=D, seed=0, min_len=5):
    g = torch.Generator().manual_seed(seed)
    lengths = torch.randint(min_len, t + 1, (b,), generator=g)
    lengths[0] = t
    mask = torch.arange(t)[None] < lengths[:, None]
    obs = torch.tanh(torch.randn(b, t, d, generator=g).cumsum(1) * 0.3)
    return {
        "obs": torch.where(mask[..., None], obs, 0.0),
        "actions": torch.randint(0, A, (b, t), generator=g),
        "rewards": torch.randint(-1, 2, (b, t), generator=g),
        "mask": mask,
        "lengths": lengths,
    }


def small_models():
    return [
        HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, action_hidden_dim=4),
        NonRecurrent(D, A, latent_dim=4, hidden_dim=16),
        LSTMPredictor(D, A, hidden_dim=8),
    ]


# -- analytic terms ---------------------------------------------------------------


def test_gaussian_terms_match_torch_distributions():
    g = torch.Generator().manual_seed(0)
    mq, mp, x = (torch.randn(5, 7, 3, generator=g) for _ in range(3))
    sq, sp = (torch.rand(5, 7, 3, generator=g) + 0.1 for _ in range(2))
    ref = kl_divergence(Normal(mq, sq), Normal(mp, sp)).sum(-1)
    torch.testing.assert_close(gaussian_kl(mq, sq, mp, sp), ref)
    ref0 = kl_divergence(Normal(mq, sq), Normal(0.0, 1.0)).sum(-1)
    torch.testing.assert_close(kl_to_standard_normal(mq, sq), ref0)
    torch.testing.assert_close(gaussian_log_prob(x, mq, sq), Normal(mq, sq).log_prob(x).sum(-1))


def test_reward_heads_match_torch_distributions():
    s = torch.randn(4, 5, 3)
    r = torch.randint(-1, 2, (4, 5))
    cat = RewardModel(3, 8, "categorical")
    torch.testing.assert_close(cat.log_prob(r, s), Categorical(logits=cat(s)).log_prob(r + 1))
    gauss = RewardModel(3, 8, "gaussian")
    out = gauss(s)
    ref = Normal(out[..., 0], torch.nn.functional.softplus(out[..., 1]) + 1e-4).log_prob(r.float())
    torch.testing.assert_close(gauss.log_prob(r, s), ref)


def test_elbo_terms_match_torch_distributions():
    model = HapticPOMDP(D, A, latent_dim=4, hidden_dim=16)
    batch = make_batch()
    noise = torch.randn(4, 12, 4)
    terms = model.elbo(batch, noise=noise)
    mask = batch["mask"]
    mean, std = model.encode(batch["obs"], batch["actions"])
    s = mean + std * noise
    q = Normal(mean, std)
    kl0 = kl_divergence(Normal(mean[:, 0], std[:, 0]), Normal(0.0, 1.0)).sum(-1)
    p_mean, p_std = model.transition(s[:, :-1], one_hot(batch["actions"][:, 1:], A))
    kls = kl_divergence(Normal(mean[:, 1:], std[:, 1:]), Normal(p_mean, p_std)).sum(-1)
    o_mean, o_std = model.observation(s)
    ll = Normal(o_mean, o_std).log_prob(batch["obs"]).sum(-1)
    rl = Categorical(logits=model.reward(s)).log_prob(batch["rewards"] + 1)
    torch.testing.assert_close(terms["kl_init"], kl0)
    torch.testing.assert_close(terms["kl_transition"], (kls * mask[:, 1:]).sum(1))
    torch.testing.assert_close(terms["obs_loglik"], (ll * mask).sum(1))
    torch.testing.assert_close(terms["reward_loglik"], (rl * mask).sum(1))
    expected = terms["obs_loglik"] + terms["reward_loglik"] - kl0 - terms["kl_transition"]
    torch.testing.assert_close(terms["elbo"], expected)
    torch.testing.assert_close(terms["objective"], terms["elbo"])
    assert q.batch_shape == (4, 12, 4)


# -- linear-Gaussian oracle --------------------------------------------------------


def _mvn_logpdf(x, mean, cov):
    diff = x - mean
    _, logdet = np.linalg.slogdet(cov)
    return -0.5 * (diff @ np.linalg.solve(cov, diff) + logdet + len(x) * np.log(2 * np.pi))


def kalman(obs, act1h, a_mat, b_mat, c_mat, q_cov, r_cov):
    """Exact log p(o_1..T | a) and the smoothed marginals (RTS) of a linear-Gaussian SSM."""
    t_len, s_dim = len(obs), a_mat.shape[0]
    m, p = np.zeros(s_dim), np.eye(s_dim)
    ll, mf, pf, mp, pp = 0.0, [], [], [], []
    for t in range(t_len):
        if t > 0:
            m, p = a_mat @ m + b_mat @ act1h[t], a_mat @ p @ a_mat.T + q_cov
        mp.append(m), pp.append(p)
        s_cov = c_mat @ p @ c_mat.T + r_cov
        ll += _mvn_logpdf(obs[t], c_mat @ m, s_cov)
        gain = p @ c_mat.T @ np.linalg.inv(s_cov)
        m, p = m + gain @ (obs[t] - c_mat @ m), (np.eye(s_dim) - gain @ c_mat) @ p
        mf.append(m), pf.append(p)
    ms, ps = [mf[-1]], [pf[-1]]
    for t in range(t_len - 2, -1, -1):
        j = pf[t] @ a_mat.T @ np.linalg.inv(pp[t + 1])
        ms.insert(0, mf[t] + j @ (ms[0] - mp[t + 1]))
        ps.insert(0, pf[t] + j @ (ps[0] - pp[t + 1]) @ j.T)
    return ll, np.array(ms), np.array(ps)


def linear_gaussian_system(s_dim=2, d=3, t_len=10, seed=0):
    rng = np.random.default_rng(seed)
    a_mat = np.array([[0.9, 0.2], [-0.2, 0.9]])[:s_dim, :s_dim]
    b_mat = rng.normal(0, 0.5, (s_dim, A))
    c_mat = rng.normal(0, 1.0, (d, s_dim))
    q_std, r_std = np.full(s_dim, 0.3), np.full(d, 0.4)
    actions = rng.integers(0, A, t_len)
    act1h = np.eye(A)[actions]
    s = rng.normal(size=s_dim)
    obs = []
    for t in range(t_len):
        if t > 0:
            s = a_mat @ s + b_mat @ act1h[t] + q_std * rng.normal(size=s_dim)
        obs.append(c_mat @ s + r_std * rng.normal(size=d))
    return np.array(obs), act1h, a_mat, b_mat, c_mat, q_std, r_std


def lg_elbo(q_mean, q_std, obs, act1h, a_mat, b_mat, c_mat, q_std_t, r_std, n=4000, seed=0):
    """Monte-Carlo mean and standard error of sequence_elbo with linear-Gaussian factors."""
    t64 = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float64)  # noqa: E731
    am, bm, cm, qs, rs = map(t64, (a_mat, b_mat, c_mat, q_std_t, r_std))
    rep = lambda x: t64(x)[None].expand(n, *np.shape(x))  # noqa: E731

    def transition(s, a):
        return s @ am.T + a @ bm.T, qs.expand(s.shape)

    def obs_log_prob(o, s):
        return gaussian_log_prob(o, s @ cm.T, rs)

    mask = torch.ones(n, len(obs), dtype=torch.bool)
    gen = torch.Generator().manual_seed(seed)
    terms = sequence_elbo(rep(q_mean), rep(q_std), rep(obs), rep(act1h), mask, transition, obs_log_prob, generator=gen)
    e = terms["elbo"].numpy()
    return e.mean(), e.std() / np.sqrt(n)


def joint_gaussian_loglik(obs, act1h, a_mat, b_mat, c_mat, q_std, r_std):
    """log p(o_1..T | a) from the joint Gaussian of all observations (checks the filter)."""
    t_len, s_dim = len(obs), a_mat.shape[0]
    lower = np.eye(t_len * s_dim)
    for t in range(1, t_len):
        lower[t * s_dim : (t + 1) * s_dim, (t - 1) * s_dim : t * s_dim] = -a_mat
    inv = np.linalg.inv(lower)
    drive = np.concatenate([np.zeros(s_dim)] + [b_mat @ act1h[t] for t in range(1, t_len)])
    noise = np.diag(np.concatenate([np.ones(s_dim)] + [q_std**2] * (t_len - 1)))
    big_c = np.kron(np.eye(t_len), c_mat)
    cov = big_c @ inv @ noise @ inv.T @ big_c.T + np.kron(np.eye(t_len), np.diag(r_std**2))
    return _mvn_logpdf(obs.reshape(-1), big_c @ inv @ drive, cov)


def test_elbo_below_kalman_log_likelihood():
    obs, act1h, a_mat, b_mat, c_mat, q_std, r_std = linear_gaussian_system()
    ll, ms, ps = kalman(obs, act1h, a_mat, b_mat, c_mat, np.diag(q_std**2), np.diag(r_std**2))
    assert ll == pytest.approx(joint_gaussian_loglik(obs, act1h, a_mat, b_mat, c_mat, q_std, r_std))
    smoothed_std = np.sqrt(np.diagonal(ps, axis1=1, axis2=2))
    elbo, sem = lg_elbo(ms, smoothed_std, obs, act1h, a_mat, b_mat, c_mat, q_std, r_std)
    assert elbo + 4 * sem < ll
    assert ll - elbo < 0.2 * abs(ll) + 5  # the smoothed marginals give a near-tight bound
    # any other q (here an untrained recognition network) is further below
    model = HapticPOMDP(3, A, latent_dim=2, hidden_dim=8)
    with torch.no_grad():
        qm, qs = model.encode(torch.as_tensor(obs[None], dtype=torch.float32), act1h.argmax(1)[None])
    elbo_r, sem_r = lg_elbo(qm[0].double(), qs[0].double(), obs, act1h, a_mat, b_mat, c_mat, q_std, r_std)
    assert elbo_r + 4 * sem_r < elbo


def test_elbo_exact_for_exact_posterior_single_step():
    obs, act1h, a_mat, b_mat, c_mat, q_std, r_std = linear_gaussian_system(t_len=1, seed=3)
    ll, ms, ps = kalman(obs, act1h, a_mat, b_mat, c_mat, np.diag(q_std**2), np.diag(r_std**2))
    # with one step and a diagonal posterior, the bound is tight: make C's columns orthogonal
    c_orth = np.linalg.qr(c_mat)[0] * np.array([1.5, 0.7])
    ll, ms, ps = kalman(obs, act1h, a_mat, b_mat, c_orth, np.diag(q_std**2), np.diag(r_std**2))
    assert abs(ps[0][0, 1]) < 1e-12
    elbo, sem = lg_elbo(ms, np.sqrt(np.diag(ps[0]))[None], obs, act1h, a_mat, b_mat, c_orth, q_std, r_std, n=20000)
    assert abs(elbo - ll) < 4 * sem + 1e-6


# -- structure -------------------------------------------------------------------------


def test_padding_never_changes_the_elbo():
    model = HapticPOMDP(D, A, latent_dim=4, hidden_dim=16)
    batch = make_batch()
    padded = {k: v.clone() for k, v in batch.items()}
    extra = 5  # 12 + 5 steps: not a multiple of torch's 16-block sampler
    padded["obs"] = torch.cat([batch["obs"], torch.full((4, extra, D), float("nan"))], 1)
    padded["obs"][:, :12] = torch.where(batch["mask"][..., None], batch["obs"], 5.0)
    padded["actions"] = torch.cat([batch["actions"], torch.full((4, extra), 2)], 1)
    padded["rewards"] = torch.cat([batch["rewards"], torch.full((4, extra), -1)], 1)
    padded["mask"] = torch.cat([batch["mask"], torch.zeros(4, extra, dtype=torch.bool)], 1)
    for opts in (None, LossOptions(free_nats=0.5, overshoot_horizon=3)):
        a = model.elbo(batch, torch.Generator().manual_seed(1), opts)
        b = model.elbo(padded, torch.Generator().manual_seed(1), opts)
        for key in a:
            torch.testing.assert_close(a[key], b[key], msg=key)


@pytest.mark.parametrize("model", small_models(), ids=lambda m: type(m).__name__)
def test_features_are_causal(model):
    batch = make_batch(min_len=12)
    k = 6
    obs2, act2 = batch["obs"].clone(), batch["actions"].clone()
    obs2[:, k:] += 0.5
    act2[:, k:] = (act2[:, k:] + 1) % A
    with torch.no_grad():
        f1 = model.features(batch["obs"], batch["actions"])
        f2 = model.features(obs2, act2)
    torch.testing.assert_close(f1[:, :k], f2[:, :k], rtol=0, atol=1e-6)
    assert (f1[:, k] - f2[:, k]).abs().max() > 1e-4
    if isinstance(model, HapticPOMDP):
        _, s1 = model.encode(batch["obs"], batch["actions"])
        _, s2 = model.encode(obs2, act2)
        torch.testing.assert_close(s1[:, :k], s2[:, :k], rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "model",
    small_models()
    + [
        HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, reward_head="gaussian", std_floor=0.1),
        HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, identity_init_transition=True),
    ],
    ids=lambda m: type(m).__name__,
)
def test_gradients_reach_every_parameter(model):
    loss, terms = model.loss(make_batch(), torch.Generator().manual_seed(0), LossOptions(overshoot_horizon=2))
    loss.backward()
    assert np.isfinite(float(loss.detach())) and all(np.isfinite(v) for v in terms.values())
    for name, p in model.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name


@pytest.mark.parametrize("model", small_models() + [ChancePredictor(D)], ids=lambda m: type(m).__name__)
def test_models_obey_the_interface(model):
    batch = make_batch()
    if isinstance(model, ChancePredictor):
        model.fit(batch)
    b, t = batch["actions"].shape
    with torch.no_grad():
        feats = model.features(batch["obs"], batch["actions"])
        assert feats.shape == (b, t, model.feature_dim)
        nxt = model.step(feats[:, 3], batch["actions"][:, 4])
        assert nxt.shape == (b, model.feature_dim)
        preds = model.predict(batch["obs"], batch["actions"], horizons=(1, 3))
        assert sorted(preds) == [1, 3] and all(p.shape == (b, t, D) for p in preds.values())
        # filter() gives the same features as features() on the same history
        filt = model.filter(b)
        online = torch.stack([filt.step(batch["obs"][:, i], batch["actions"][:, i]) for i in range(t)], 1)
    torch.testing.assert_close(online, feats, rtol=1e-5, atol=1e-5)
    # the config rebuilds an identical model
    twin = type(model)(**model.config)
    assert twin.state_dict().keys() == model.state_dict().keys()
    if not isinstance(model, ChancePredictor):
        for key, value in model.state_dict().items():
            torch.testing.assert_close(twin.state_dict()[key], value)


@pytest.mark.parametrize("model", small_models()[:2], ids=lambda m: type(m).__name__)
def test_predict_rolls_step_and_decode(model):
    batch = make_batch(min_len=12)
    with torch.no_grad():
        preds = model.predict(batch["obs"], batch["actions"], horizons=(0, 1, 2))
        feats = model.features(batch["obs"], batch["actions"])
        s1 = model.step(feats[:, 4], batch["actions"][:, 5])
        s2 = model.step(s1, batch["actions"][:, 6])
        torch.testing.assert_close(preds[0][:, 4], model.decode(feats[:, 4]))
        torch.testing.assert_close(preds[2][:, 4], model.decode(s2))


def test_lstm_multistep_feeds_its_predictions_back():
    model = LSTMPredictor(D, A, hidden_dim=8)
    batch = make_batch(min_len=12)
    with torch.no_grad():
        preds = model.predict(batch["obs"], batch["actions"], horizons=(1, 2))
        feats = model.features(batch["obs"], batch["actions"])
        obs2, act2 = batch["obs"][:, :6].clone(), batch["actions"][:, :6]
        obs2[:, 5] = preds[1][:, 4]  # replace o_5 by its own prediction from t = 4
        h5 = model.features(obs2, act2)[:, 5]
        torch.testing.assert_close(h5, model.step(feats[:, 4], batch["actions"][:, 5]))
        o6 = model.head(torch.cat([h5[:, :8], one_hot(batch["actions"][:, 6], A)], -1))
    torch.testing.assert_close(preds[2][:, 4], o6)


def test_future_actions_and_seeded_randomness():
    acts = torch.tensor([[0, 1, 1, 2]])
    assert future_actions(acts, 2).tolist() == [[[1, 1], [1, 2], [2, 2], [2, 2]]]
    state = torch.get_rng_state()
    m1, m2 = HapticPOMDP(D, A, seed=3), HapticPOMDP(D, A, seed=3)
    assert torch.equal(torch.get_rng_state(), state)  # construction leaves global RNG alone
    for p1, p2 in zip(m1.parameters(), m2.parameters()):
        assert torch.equal(p1, p2)
    batch = make_batch()
    f = [m1.features(batch["obs"], batch["actions"], True, torch.Generator().manual_seed(5)) for _ in range(2)]
    assert torch.equal(f[0], f[1])
    x = standard_normal((2, 3, 4), torch.Generator().manual_seed(0), torch.zeros(()))
    y = standard_normal((2, 5, 4), torch.Generator().manual_seed(0), torch.zeros(()))
    assert torch.equal(x, y[:, :3])  # per-step noise: longer sequences extend, never reshuffle


# -- options of ours: the change decoder, the frame-change input, the reward weight -------------------


def test_delta_decoder_predicts_persistence_plus_decoded_changes():
    batch = make_batch(min_len=12)
    model = HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, observation_mode="delta", seed=1).eval()
    with torch.no_grad():
        preds = model.predict(batch["obs"], batch["actions"], horizons=(0, 1, 2))
        feats = model.features(batch["obs"], batch["actions"])
        s1 = model.step(feats[:, 4], batch["actions"][:, 5])
        s2 = model.step(s1, batch["actions"][:, 6])
        torch.testing.assert_close(preds[0], batch["obs"])
        torch.testing.assert_close(preds[1][:, 4], batch["obs"][:, 4] + model.decode(s1))
        torch.testing.assert_close(preds[2][:, 4], batch["obs"][:, 4] + model.decode(s1) + model.decode(s2))
        # a decoder that explains no change is the persistence forecast
        last = model.observation.net[-1]
        assert isinstance(last, torch.nn.Linear)
        last.weight.zero_()
        last.bias.zero_()
        assert torch.count_nonzero(model.decode(feats[:, 0])) == 0
        torch.testing.assert_close(model.predict(batch["obs"], batch["actions"], horizons=(3,))[3], batch["obs"])


def test_delta_decoder_scores_the_change_of_the_frame():
    batch = make_batch()
    model = HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, observation_mode="delta", seed=2)
    noise = standard_normal((4, batch["obs"].shape[1], 4), torch.Generator().manual_seed(0), batch["obs"])
    terms = model.elbo(batch, noise=noise)
    q_mean, q_std = model.encode(batch["obs"], batch["actions"])
    states = q_mean + q_std * noise
    prev = torch.cat([torch.zeros_like(batch["obs"][:, :1]), batch["obs"][:, :-1]], 1)
    ll = model.observation.log_prob(batch["obs"] - prev, states)
    want = torch.where(batch["mask"], ll, torch.zeros(())).sum(1)
    torch.testing.assert_close(terms["obs_loglik"], want)
    # overshooting scores the rolled-out states against the later changes of the frame
    over = model.elbo(batch, noise=noise, options=LossOptions(overshoot_horizon=2))["overshoot_loglik"]
    z1 = model.transition(states, model.embed_actions(batch["actions"]).roll(-1, dims=1))[0]
    z2 = model.transition(z1, model.embed_actions(batch["actions"]).roll(-2, dims=1))[0]
    change = batch["obs"] - prev
    ll1 = model.observation.log_prob(change[:, 1:], z1[:, :-1])
    ll2 = model.observation.log_prob(change[:, 2:], z2[:, :-2])
    m = batch["mask"]
    want = (torch.where(m[:, 1:], ll1, torch.zeros(())).sum(1) + torch.where(m[:, 2:], ll2, torch.zeros(())).sum(1)) / 2
    torch.testing.assert_close(over, want)
    with pytest.raises(ValueError, match="observation_mode"):
        HapticPOMDP(D, A, observation_mode="relative")


def test_frame_change_input_is_causal_and_filters_online():
    batch = make_batch(min_len=12)
    model = HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, recognition_change=True, seed=3).eval()
    assert model.recognition.obs_lstm.input_size == 2 * D
    with torch.no_grad():
        feats = model.features(batch["obs"], batch["actions"])
        filt = model.filter(4)
        online = torch.stack([filt.step(batch["obs"][:, i], batch["actions"][:, i]) for i in range(12)], 1)
        later = batch["obs"].clone()
        later[:, 6:] += 0.5
        f2 = model.features(later, batch["actions"])
    torch.testing.assert_close(online, feats[:, :12], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(f2[:, :6], feats[:, :6], rtol=0, atol=1e-6)
    twin = HapticPOMDP(**model.config)
    assert twin.recognition_change and twin.recognition.obs_lstm.input_size == 2 * D


@pytest.mark.parametrize("continuous", [False, True])
def test_recognition_that_reads_actions_is_causal_filters_online_and_depends_on_the_actions(continuous):
    batch = continuous_batch(3) if continuous else make_batch(min_len=12)
    model = HapticPOMDP(
        D, A, latent_dim=4, hidden_dim=16, recognition_reads_actions=True, seed=3, continuous_actions=continuous
    ).eval()
    assert model.recognition.obs_lstm.input_size == D + A
    obs, actions = batch["obs"], batch["actions"]
    t = 8
    with torch.no_grad():
        feats = model.features(obs, actions)
        filt = model.filter(obs.shape[0])
        online = torch.stack([filt.step(obs[:, i], actions[:, i]) for i in range(t)], 1)
        other = actions.clone()
        other[:, 5:] = (other[:, 5:] + 1) % A if not continuous else other[:, 5:] + 1.0
        f2 = model.features(obs, other)
        plain = HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, seed=3, continuous_actions=continuous).eval()
    torch.testing.assert_close(online, feats[:, :t], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(f2[:, :5], feats[:, :5], rtol=0, atol=1e-6)  # causal in the actions
    assert not torch.allclose(f2[:, 5:t], feats[:, 5:t])
    twin = HapticPOMDP(**model.config)
    assert twin.recognition.obs_reads_actions and twin.recognition.obs_lstm.input_size == D + A
    assert "recognition_reads_actions" not in plain.config and plain.recognition.obs_lstm.input_size == D


def test_reward_weight_scales_only_the_reward_term():
    batch = make_batch()
    model = HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, seed=4)
    noise = standard_normal((4, batch["obs"].shape[1], 4), torch.Generator().manual_seed(0), batch["obs"])
    one = model.elbo(batch, options=LossOptions(), noise=noise)
    ten = model.elbo(batch, options=LossOptions(reward_weight=10.0), noise=noise)
    torch.testing.assert_close(ten["objective"] - one["objective"], 9.0 * one["reward_loglik"])
    torch.testing.assert_close(ten["elbo"], one["elbo"])  # the ELBO itself is unchanged


# -- continuous actions and model/data checks (issue #15) -----------------------------

from haptic_click.store.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from haptic_click.data import HapticDataset  # noqa: E402
from haptic_click.models import LastFramePredictor  # noqa: E402


def continuous_models(width=2):
    kw = {"continuous_actions": True}
    return [
        HapticPOMDP(
            D,
            width,
            latent_dim=4,
            hidden_dim=16,
            action_hidden_dim=4,
            observation_mode="delta",
            recognition_change=True,
            **kw,
        ),
        HapticPOMDP(D, width, latent_dim=4, hidden_dim=16, action_hidden_dim=4, **kw),
        NonRecurrent(D, width, latent_dim=4, hidden_dim=16, **kw),
        LSTMPredictor(D, width, hidden_dim=8, **kw),
    ]


def continuous_batch(width=2):
    batch = make_batch()
    g = torch.Generator().manual_seed(1)
    batch["actions"] = torch.randn(*batch["actions"].shape, width, generator=g)
    return batch


@pytest.mark.parametrize("model", continuous_models(), ids=lambda m: type(m).__name__)
def test_continuous_actions_end_to_end(model, tmp_path):
    batch = continuous_batch()
    loss, _ = model.loss(batch, torch.Generator().manual_seed(0))
    loss.backward()
    assert torch.isfinite(loss)
    obs, actions = batch["obs"], batch["actions"]
    with torch.no_grad():
        feats = model.features(obs, actions)
        filt = model.filter(obs.shape[0])
        online = torch.stack([filt.step(obs[:, t], actions[:, t]) for t in range(obs.shape[1])], 1)
        torch.testing.assert_close(online, feats, rtol=1e-5, atol=1e-5)
        preds = model.predict(obs, actions, (0, 1, 3))
        assert preds[3].shape == obs.shape
        nxt = model.step(feats[:, 0], actions[:, 1])
        assert nxt.shape == feats[:, 0].shape
        # the actions matter: other vectors, other predictions
        assert not torch.allclose(model.predict(obs, actions * 3.0, (3,))[3], preds[3])
    assert model.config["continuous_actions"] is True
    save_checkpoint(model, tmp_path / "m.pt")
    back = load_checkpoint(tmp_path / "m.pt")
    assert back.continuous_actions
    torch.testing.assert_close(back.predict(obs, actions, (3,))[3], preds[3])


def test_models_of_phases_keep_their_config():
    for m in small_models():
        assert "continuous_actions" not in m.config and not m.continuous_actions


def test_future_actions_of_vectors():
    a = torch.arange(2 * 4 * 3, dtype=torch.float32).reshape(2, 4, 3)
    ahead = future_actions(a, 2)
    assert ahead.shape == (2, 4, 2, 3)
    torch.testing.assert_close(ahead[:, 0, 0], a[:, 1])
    torch.testing.assert_close(ahead[:, 3, 1], a[:, 3])  # beyond the end: the last one repeated
    assert future_actions(a, 0).shape == (2, 4, 0, 3)


@pytest.mark.parametrize("model", small_models(), ids=lambda m: type(m).__name__)
def test_mismatches_are_one_line_errors_naming_the_field(model):
    batch = make_batch()
    name = type(model).__name__
    with pytest.raises(ValueError, match=f"{name}: field 'obs': expected {D} channels"):
        model.loss({**batch, "obs": torch.zeros(4, 12, D + 2)})
    with pytest.raises(ValueError, match=rf"{name}: field 'actions': phase 5 outside \[0, 3\)"):
        model.loss({**batch, "actions": batch["actions"] * 0 + 5})
    with pytest.raises(ValueError, match=f"{name}: field 'actions': continuous"):
        model.features(batch["obs"], batch["actions"] + 0.5)
    cont = continuous_models(width=2)[0]
    with pytest.raises(ValueError, match=r"HapticPOMDP: field 'actions': expected continuous actions, floats \[\.+, 2"):
        cont.features(batch["obs"], batch["actions"])


def test_check_data_names_width_kind_and_count():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3, 5, D)).astype(np.float32)
    phases = HapticDataset(obs, np.zeros((3, 5), int), np.zeros((3, 5), int), [5, 5, 5], [1, 0, 1], n_actions=3)
    vectors = phases.with_obs(obs)
    vectors = HapticDataset(
        obs, rng.normal(size=(3, 5, 2)), vectors.rewards, vectors.lengths, vectors.success, n_actions=None
    )
    m = HapticPOMDP(D, 3, latent_dim=4, hidden_dim=8)
    m.check_data(phases, "train")
    with pytest.raises(
        ValueError, match=f"train data: field 'obs': {D + 1} channels, but HapticPOMDP was built for obs_dim={D}"
    ):
        m.check_data(phases.with_obs(np.zeros((3, 5, D + 1))), "train")
    with pytest.raises(
        ValueError, match="val data: field 'actions': continuous actions, but HapticPOMDP was built for discrete"
    ):
        m.check_data(vectors, "val")
    with pytest.raises(ValueError, match="field 'n_actions': 3, but LastFramePredictor was built for n_actions=4"):
        LastFramePredictor(D, 4).check_data(phases)
    from haptic_click.learn.train import ELBOConfig, train_elbo

    with pytest.raises(ValueError, match="field 'obs'"):
        train_elbo(
            HapticPOMDP(D + 1, 3, latent_dim=4, hidden_dim=8), phases, config=ELBOConfig(epochs=1), progress=False
        )


def test_train_elbo_warns_on_raw_counts():
    from haptic_click.data.normalise import ScaleWarning
    from haptic_click.learn.train import ELBOConfig, train_elbo

    rng = np.random.default_rng(0)
    raw = HapticDataset(
        rng.uniform(14000, 51000, (4, 6, D)), np.zeros((4, 6), int), np.zeros((4, 6), int), [6] * 4, [1, 0, 1, 0]
    )
    with pytest.warns(ScaleWarning, match="train data: field 'obs': 99th percentile of |value| is"):
        train_elbo(LSTMPredictor(D, 3, hidden_dim=4), raw, config=ELBOConfig(epochs=1), progress=False)
