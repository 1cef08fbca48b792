"""Closed-loop policies and `closed_loop`: online filter = offline features, validation, phases, seeds."""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest
import torch

import haptic_click as hc
from haptic_click.data import HapticDataset
from haptic_click.evaluate import closed_loop
from haptic_click.models import HapticPOMDP, LSTMPredictor, NonRecurrent
from haptic_click.models.base import seeded_init
from haptic_click.control.policy import LatentQPolicy, ThresholdPolicy, plan_hold_steps
from haptic_click.learn.qlearn import QNetwork
from haptic_click.sim.seeding import PURPOSES, episode_seeds
from haptic_click.sim.stats import wilson_interval

closed_loop_module = importlib.import_module("haptic_click.control.closed_loop")  # the module: its function shadows it

D, A = 44, 3


@pytest.fixture(scope="module")
def stirrer() -> HapticDataset:
    return hc.load_standard("knobs-v2", "stirrer")


MODELS = {
    "pomdp": lambda: HapticPOMDP(D, A, latent_dim=4, hidden_dim=16, action_hidden_dim=4, seed=0),
    "lstm": lambda: LSTMPredictor(D, A, hidden_dim=8, seed=0),
    "non_recurrent": lambda: NonRecurrent(D, A, latent_dim=4, hidden_dim=16, seed=0),
}


def make_q(feature_dim: int, seed: int = 0) -> QNetwork:
    with seeded_init(seed):
        return QNetwork(feature_dim, A, 8).eval()


def constant_q(feature_dim: int, values) -> QNetwork:
    """Q(s, .) = values whatever s."""
    q = QNetwork(feature_dim, A, 3)
    with torch.no_grad():
        for p in q.parameters():
            p.zero_()
        q.net[-1].bias.copy_(torch.tensor(values, dtype=torch.float32))
    return q.eval()


def tiny_policy(name="pomdp", hold_steps=None, q_seed=0) -> LatentQPolicy:
    model = MODELS[name]()
    return LatentQPolicy(model, make_q(model.feature_dim, q_seed), hold_steps=hold_steps)


# -- the online filter of a policy = offline features on the same history ------------------


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("hold_steps", [2, 6])
def test_online_states_equal_offline_features(stirrer, name, hold_steps):
    data = stirrer[np.arange(6)]
    policy = tiny_policy(name, hold_steps)
    n, t_max = len(data), data.padded_length
    policy.reset(n)
    feats, used, qs = [], [], []
    step = policy.filter.step

    def spy(obs, prev_action):
        out = step(obs, prev_action)
        feats.append(out.clone())
        used.append(np.asarray(prev_action).copy())
        return out

    policy.filter.step = spy
    returned = []
    for t in range(t_max):  # recorded frames, padding included (the padding is masked below)
        returned.append(policy.act(data.obs[:, t]))
        qs.append(policy.last_q.copy())
    online = torch.stack(feats, 1)  # [N, T, F]
    actions = np.stack(used, 1)  # a_t the policy fed with o_t: its own previous decision
    assert (actions[:, 0] == 0).all(), "after reset the previous action is hold"
    np.testing.assert_array_equal(actions[:, 1:], np.stack(returned, 1)[:, :-1])  # o_t is filtered with a_t
    assert len(np.unique(actions)) > 1, "the test needs a history with several phases"
    with torch.no_grad():
        offline = policy.model.features(torch.from_numpy(data.obs), torch.from_numpy(actions))
        q_offline = policy.q(offline).numpy()
    mask = data.mask
    assert online.shape == offline.shape
    np.testing.assert_allclose(online.numpy()[mask], offline.numpy()[mask], atol=2e-5, rtol=1e-4)
    np.testing.assert_allclose(np.stack(qs, 1)[mask], q_offline[mask], atol=2e-5, rtol=1e-4)


@pytest.mark.parametrize("name", list(MODELS))
def test_online_states_equal_offline_features_on_the_recorded_actions(stirrer, name):
    """The filter itself on one recorded episode with its recorded phases."""
    model = MODELS[name]().eval()
    i = 3
    n_i = int(stirrer.lengths[i])
    obs, acts = stirrer.obs[i : i + 1], stirrer.actions[i : i + 1]
    filt = model.filter(1)
    online = torch.stack([filt.step(torch.from_numpy(obs[:, t]), torch.from_numpy(acts[:, t])) for t in range(n_i)], 1)
    with torch.no_grad():
        offline = model.features(torch.from_numpy(obs), torch.from_numpy(acts))[:, :n_i]
    np.testing.assert_allclose(online.numpy(), offline.numpy(), atol=2e-5, rtol=1e-4)


# -- act(): validation, phases, hold -------------------------------------------------------


@pytest.mark.parametrize(
    "bad", [np.zeros(43), np.zeros((2, D)), np.zeros((1, 1, D)), np.zeros(()), np.zeros((1, D + 1))]
)
def test_act_rejects_wrong_shapes(bad):
    policy = tiny_policy()
    with pytest.raises(ValueError, match="shape"):
        policy.act(bad)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_act_rejects_non_finite_frames(value):
    for policy in (tiny_policy(), ThresholdPolicy()):
        frame = np.zeros(D)
        frame[5] = value
        with pytest.raises(ValueError, match="finite"):
            policy.act(frame)


def test_batch_policy_rejects_a_single_frame_and_wrong_counts():
    policy = tiny_policy()
    policy.reset(3)
    for bad in (np.zeros(D), np.zeros((2, D)), np.zeros((4, D))):
        with pytest.raises(ValueError):
            policy.act(bad)
    policy.act(np.zeros((3, D)))  # the right count works


def test_constructor_and_reset_validation():
    model = MODELS["pomdp"]()
    with pytest.raises(ValueError, match="features"):
        LatentQPolicy(model, make_q(model.feature_dim + 1))
    with pytest.raises(ValueError, match="hold_steps"):
        LatentQPolicy(model, make_q(model.feature_dim), hold_steps=-1)
    for policy in (LatentQPolicy(model, make_q(model.feature_dim)), ThresholdPolicy()):
        with pytest.raises(ValueError):
            policy.reset(0)


def test_phases_never_go_backwards_even_when_q_prefers_it():
    model = MODELS["pomdp"]()
    q = constant_q(model.feature_dim, [0.0, 0.0, 10.0])  # stop now
    policy = LatentQPolicy(model, q)
    rng = np.random.default_rng(0)
    assert policy.act(rng.uniform(-1, 1, D)) == 2
    with torch.no_grad():
        q.net[-1].bias.copy_(torch.tensor([10.0, 5.0, 0.0]))  # now hold is best, rotate second
    assert [policy.act(rng.uniform(-1, 1, D)) for _ in range(5)] == [2] * 5
    policy.reset()
    assert [policy.act(rng.uniform(-1, 1, D)) for _ in range(3)] == [0] * 3  # reset forgets the phase


@pytest.mark.parametrize("name", list(MODELS))
def test_phases_are_monotone_in_batches(name):
    rng = np.random.default_rng(1)
    for q_seed in range(4):
        policy = tiny_policy(name, q_seed=q_seed)
        policy.reset(16)
        prev = np.zeros(16, np.int64)
        for _ in range(30):
            a = policy.act(rng.uniform(-1, 1, (16, D)))
            assert a.dtype == np.int64 and a.shape == (16,)
            assert ((a >= prev) & (a >= 0) & (a < A)).all()
            prev = a


@pytest.mark.parametrize("hold", [0, 1, 4])
def test_hold_steps_are_honoured(hold):
    model = MODELS["pomdp"]()
    frames = np.random.default_rng(2).uniform(-1, 1, (10, D))
    stop_first = LatentQPolicy(model, constant_q(model.feature_dim, [0.0, 1.0, 5.0]), hold_steps=hold)
    assert [stop_first.act(f) for f in frames] == [0] * hold + [2] * (10 - hold)
    hold_forever = LatentQPolicy(model, constant_q(model.feature_dim, [5.0, 1.0, 0.0]), hold_steps=hold)
    assert [hold_forever.act(f) for f in frames] == [0] * hold + [1] * (10 - hold), (
        "after the nominal hold the policy must rotate (it may not hold on)"
    )
    free = LatentQPolicy(model, constant_q(model.feature_dim, [5.0, 1.0, 0.0]))
    assert [free.act(f) for f in frames] == [0] * 10  # hold_steps=None: Q chooses every phase


def test_plan_hold_steps_is_the_median_hold_minus_one():
    acts = [np.array([0, 0, 0, 1, 2]), np.array([0, 0, 0, 0, 0, 1, 1, 2]), np.array([0] * 7 + [1, 2])]
    data = HapticDataset.from_arrays([np.zeros((len(a), 4), np.float32) for a in acts], acts, n_actions=3)
    assert plan_hold_steps(data) == 4  # rotation starts at rows 3, 5, 7: the median 5 means 4 held acts


# -- ThresholdPolicy -----------------------------------------------------------------------


def test_threshold_fit_reads_only_frames_phases_and_labels(stirrer):
    train = stirrer[np.arange(0, 200, 2)]
    fitted = ThresholdPolicy.fit(train)
    stripped = HapticDataset(train.obs, train.actions, train.rewards, train.lengths, train.success)
    assert stripped.truth == {} and stripped.meta == {}
    flipped = HapticDataset(train.obs, train.actions, train.rewards, train.lengths, ~train.success)
    for other in (ThresholdPolicy.fit(stripped), ThresholdPolicy.fit(flipped)):
        assert other.threshold == fitted.threshold and other.hold == fitted.hold
        assert other.train_score == fitted.train_score
    assert fitted.hold == plan_hold_steps(train)
    assert math.isfinite(fitted.threshold) and fitted.threshold > 0


def test_threshold_fit_depends_on_the_labels(stirrer):
    train = stirrer[np.arange(0, 200, 2)]
    fitted = ThresholdPolicy.fit(train)
    shuffled = train.rewards[np.random.default_rng(0).permutation(len(train))]
    moved = HapticDataset(train.obs, train.actions, shuffled, train.lengths, train.success)
    assert ThresholdPolicy.fit(moved).train_score != fitted.train_score


def test_threshold_act_obeys_its_threshold():
    policy = ThresholdPolicy(threshold=1.0, hold=2, obs_dim=4)
    z = np.zeros(4)
    step = lambda v: np.array([v, 0.0, 0.0, 0.0])  # noqa: E731
    # hold twice (a big change during the hold does not trigger), then rotate
    assert [policy.act(f) for f in (z, step(3.0), z)] == [0, 0, 1]
    # changes at or below the threshold keep rotating (strict >)
    assert [policy.act(f) for f in (step(0.5), step(1.0), step(2.0), step(1.5))] == [1, 1, 1, 1]
    assert policy.act(step(3.0)) == 2  # a change of 1.5 > 1.0: stop
    assert [policy.act(f) for f in (z, z, step(5.0))] == [2, 2, 2]  # and stay stopped


def test_threshold_batch_equals_single_episodes():
    rng = np.random.default_rng(3)
    frames = np.cumsum(rng.normal(0, 0.4, (3, 20, D)), axis=1)
    batch = ThresholdPolicy(threshold=2.5, hold=3)
    batch.reset(3)
    out_b = np.stack([batch.act(frames[:, t]) for t in range(20)], 1)
    for i in range(3):
        single = ThresholdPolicy(threshold=2.5, hold=3)
        out_s = [single.act(frames[i, t]) for t in range(20)]
        assert all(isinstance(a, int) for a in out_s)
        assert out_b[i].tolist() == out_s
    assert len(np.unique(out_b)) == 3


@pytest.mark.parametrize("name", list(MODELS))
def test_latent_policy_batch_equals_single_episodes(stirrer, name):
    data = stirrer[np.arange(3)]
    batch = tiny_policy(name, hold_steps=2)
    batch.reset(3)
    out_b, q_b = [], []
    for t in range(20):
        out_b.append(batch.act(data.obs[:, t]))
        q_b.append(batch.last_q)
    out_b, q_b = np.stack(out_b, 1), np.stack(q_b, 1)
    assert out_b.dtype == np.int64
    for i in range(3):
        single = tiny_policy(name, hold_steps=2)
        out_s, q_s = [], []
        for t in range(20):
            a = single.act(data.obs[i, t])
            assert isinstance(a, int)
            out_s.append(a)
            q_s.append(single.last_q[0])
        assert out_b[i].tolist() == out_s
        np.testing.assert_allclose(q_b[i], np.stack(q_s), atol=1e-5)


# -- closed_loop -----------------------------------------------------------------------------


def _canon(result):
    """A comparable copy of a closed_loop result (arrays to lists, NaN to None)."""
    out = {}
    for k, v in result.items():
        if isinstance(v, np.ndarray):
            v = [None if isinstance(x, float) and math.isnan(x) else x for x in v.tolist()]
        out[k] = v
    return out


@pytest.fixture(scope="module")
def threshold_policy(stirrer):
    return ThresholdPolicy.fit(stirrer)


def test_closed_loop_is_reproducible_for_a_seed(threshold_policy):
    r1 = closed_loop(threshold_policy, "stirrer", 12, seed=5)
    r2 = closed_loop(threshold_policy, "stirrer", 12, seed=5)
    assert _canon(r1) == _canon(r2)
    r3 = closed_loop(threshold_policy, "stirrer", 12, seed=5, batch_size=5)  # batching does not matter
    assert _canon(r1) == _canon(r3)


def test_closed_loop_differs_for_another_seed(threshold_policy):
    r0 = closed_loop(threshold_policy, "stirrer", 12, seed=0, keep_rollout=True)
    r1 = closed_loop(threshold_policy, "stirrer", 12, seed=1, keep_rollout=True)
    first = lambda r: np.concatenate([o["obs"][:, 0] for o in r["rollouts"]])  # noqa: E731
    assert not np.array_equal(first(r0), first(r1))
    strip = lambda r: {k: v for k, v in _canon(r).items() if k != "rollouts"}  # noqa: E731
    assert strip(r0) != strip(r1)


def test_closed_loop_latent_policy_reproducible():
    policy = tiny_policy("pomdp", hold_steps=5)
    r1, r2 = closed_loop(policy, "fan", 6, seed=2), closed_loop(policy, "fan", 6, seed=2)
    assert _canon(r1) == _canon(r2)


def test_closed_loop_result_and_wilson_interval(threshold_policy):
    r = closed_loop(threshold_policy, "stirrer", 20, seed=0)
    n, k = r["episodes"], r["successes"]
    assert n == 20 and k == int(r["success"].sum()) and r["rate"] == k / n
    lo, hi = r["ci95"]
    assert 0.0 <= lo <= r["rate"] <= hi <= 1.0
    assert (lo, hi) == pytest.approx(wilson_interval(k, n))
    assert sum(r["failures"].values()) == n - k
    assert r["success"].shape == r["failure"].shape == r["stop_delay_s"].shape == (n,)
    assert all(bool(f) != bool(s) for f, s in zip(r["failure"], r["success"]))
    assert np.isnan(r["stop_delay_s"][~r["success"]]).all()
    assert np.isfinite(r["stop_delay_s"][r["success"]]).all()
    assert r["timing"]["n"] == k
    if k:
        assert r["timing"]["mean_s"] == pytest.approx(float(np.mean(r["stop_delay_s"][r["success"]])))
    for bad in (0, -1, 2.5):
        with pytest.raises(ValueError):
            closed_loop(threshold_policy, "stirrer", bad)


@pytest.mark.parametrize("k,n", [(0, 5), (5, 5), (3, 7), (100, 200)])
def test_wilson_interval_contains_the_rate(k, n):
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    assert lo < hi


def test_closed_loop_uses_evaluation_seeds_never_used_for_collection(monkeypatch, stirrer, threshold_policy):
    seen = []
    real = closed_loop_module.BatchSim

    def spy(spec, seeds, *args, **kwargs):
        seen.extend(seeds)
        return real(spec, seeds, *args, **kwargs)

    monkeypatch.setattr(closed_loop_module, "BatchSim", spy)
    r = closed_loop(threshold_policy, "stirrer", 30, seed=0, batch_size=16, keep_rollout=True)
    assert len(seen) == 30
    collect_seeds = episode_seeds(0, "collect", 0, int(stirrer.meta["episodes_run"]))
    collect_keys = {(tuple(s.entropy), s.spawn_key) for s in collect_seeds}
    for i, s in enumerate(seen):
        assert isinstance(s, np.random.SeedSequence)
        assert list(s.entropy) == [PURPOSES["evaluate"], 0] and s.spawn_key == (i,)
        assert (tuple(s.entropy), s.spawn_key) not in collect_keys
    # behaviourally: no evaluation episode starts like any episode of the training data
    first = np.concatenate([o["obs"][:, 0] for o in r["rollouts"]])
    train_first = stirrer.obs[:, 0]
    dist = np.abs(first[:, None, :] - train_first[None, :, :]).max(-1)
    assert dist.min() > 1e-6
    # and the collection stream does reproduce the training data (so the check above is meaningful)
    sim = hc.sim.BatchSim("stirrer", [collect_seeds[int(stirrer.truth["episode"][0])]])
    np.testing.assert_array_equal(sim.reset()[0], stirrer.obs[0, 0])


def test_closed_loop_tune_stream_is_apart_from_the_reported_episodes(threshold_policy):
    """Ablations run on the "tune" stream: other episodes than the "evaluate" ones reproduce reports."""
    ev = closed_loop(threshold_policy, "stirrer", 12, seed=0, keep_rollout=True)
    tu = closed_loop(threshold_policy, "stirrer", 12, seed=0, keep_rollout=True, stream="tune")
    first = lambda r: np.concatenate([o["obs"][:, 0] for o in r["rollouts"]])  # noqa: E731
    dist = np.abs(first(ev)[:, None, :] - first(tu)[None, :, :]).max(-1)
    assert dist.min() > 1e-6
    again = closed_loop(threshold_policy, "stirrer", 12, seed=0, keep_rollout=True, stream="tune")
    assert np.array_equal(first(tu), first(again))
    with pytest.raises(ValueError, match="unknown seed purpose"):
        closed_loop(threshold_policy, "stirrer", 2, seed=0, stream="train")
