"""Algorithm 1 (offline deep Q-learning in a learned state space), unit by unit.

Tiny hand-made datasets (``HapticDataset.from_arrays`` with D = 4) and a stub
``Representation`` whose features and transition are known exactly, so every
transition, reward and Bellman target can be checked by hand.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np
import pytest
import torch
from stubs import StubRepresentation

from haptic_click.learn import qlearn
from haptic_click.data import HapticDataset
from haptic_click.models import HapticPOMDP
from haptic_click.models.base import as_actions, as_obs, seeded_init
from haptic_click.control.policy import LatentQPolicy
from haptic_click.learn.qlearn import (
    QConfig,
    QEnsemble,
    QNetwork,
    Transitions,
    allowed_actions,
    bellman_targets,
    explore_transitions,
    failed_stop_starts,
    load_q,
    near_successful_stops,
    recorded_transitions,
    take_rows,
    save_q,
    train_q,
)
from haptic_click.learn.train import save_checkpoint

D, A = 4, 3


# -- fixtures: a hand-made dataset and a stub representation ----------------------

LENGTHS = [5, 3, 1, 4]
SUCCESS = [True, False, True, True]
ACTIONS = [[0, 0, 1, 1, 2], [0, 1, 2], [0], [0, 1, 1, 2]]
REWARDS = [[0, 0, 0, 0, 1], [0, 0, -1], [0], [0, 0, 0, 1]]


def hand_data(seed: int = 0) -> HapticDataset:
    rng = np.random.default_rng(seed)
    obs = [rng.uniform(-1, 1, (n, D)).astype(np.float32) for n in LENGTHS]
    return HapticDataset.from_arrays(
        obs, [np.array(a) for a in ACTIONS], [np.array(r) for r in REWARDS], success=np.array(SUCCESS), n_actions=A
    )


def index_states(data: HapticDataset) -> torch.Tensor:
    """states[i, t] = (i, t); NaN on padding, which must never reach a transition."""
    n, t = data.actions.shape
    ii, tt = np.meshgrid(np.arange(n), np.arange(t), indexing="ij")
    s = np.stack([ii, tt], -1).astype(np.float32)
    s[~data.mask] = np.nan
    return torch.from_numpy(s)


class StubRep(StubRepresentation):
    """Deterministic features (first F obs values + 0.1 * action) and a transition far away (100 + a)."""

    def __init__(self, obs_dim: int = D, n_actions: int = A, feature_dim: int = 2):
        super().__init__()
        self.obs_dim, self.n_actions, self.feature_dim = obs_dim, n_actions, feature_dim
        self._config = {"obs_dim": obs_dim, "n_actions": n_actions, "feature_dim": feature_dim}
        self.calls = 0

    def features(self, obs, actions, sample=False, generator=None):
        return as_obs(obs)[..., : self.feature_dim] + 0.1 * as_actions(actions)[..., None].float()

    def step(self, feat, action, sample=False, generator=None):
        self.calls += 1
        return torch.zeros_like(feat) + 100.0 + as_actions(action)[:, None].float()


def tiny_q(feature_dim: int = 2, seed: int = 0, hidden: int = 5) -> QNetwork:
    with seeded_init(seed):
        return QNetwork(feature_dim, A, hidden)


def constant_q(values, feature_dim: int = 2) -> QNetwork:
    """Q(s, .) = values for every s."""
    q = QNetwork(feature_dim, A, 3)
    with torch.no_grad():
        for p in q.parameters():
            p.zero_()
        q.net[-1].bias.copy_(torch.tensor(values, dtype=torch.float32))
    return q


# -- D_gt -------------------------------------------------------------------------


def test_recorded_transitions_cover_every_step_once_with_done_on_the_last():
    data = hand_data()
    tr, succ = recorded_transitions(index_states(data), data)
    assert len(tr) == sum(n - 1 for n in LENGTHS) == 9
    for f in dataclasses.fields(Transitions):
        assert getattr(tr, f.name).shape[0] == len(tr)
    assert succ.shape == (len(tr),) and succ.dtype == torch.bool
    assert torch.isfinite(tr.s).all() and torch.isfinite(tr.s2).all(), "padding reached a transition"
    pairs = [(int(i), int(t)) for i, t in tr.s.tolist()]
    expected = [(i, t) for i, n in enumerate(LENGTHS) for t in range(n - 1)]  # t + 1 < length
    assert collections.Counter(pairs) == collections.Counter(expected)
    for k, (i, t) in enumerate(pairs):
        assert tr.s2[k].tolist() == [i, t + 1]
        assert int(tr.a[k]) == ACTIONS[i][t + 1]  # a_{t+1}
        assert float(tr.r[k]) == REWARDS[i][t + 1]  # r_{t+1}
        assert int(tr.phase[k]) == ACTIONS[i][t]  # a_t, the phase executed at s_t
        assert float(tr.done[k]) == float(t + 1 == LENGTHS[i] - 1)
        assert bool(succ[k]) == SUCCESS[i]
    done_per_episode = collections.Counter(i for (i, _), d in zip(pairs, tr.done.tolist()) if d)
    assert done_per_episode == {i: 1 for i, n in enumerate(LENGTHS) if n >= 2}


def test_recorded_transitions_dtypes():
    data = hand_data()
    tr, _ = recorded_transitions(index_states(data), data)
    assert tr.a.dtype == torch.long and tr.phase.dtype == torch.long
    assert tr.r.dtype == torch.float32 and tr.done.dtype == torch.float32
    cat = Transitions.cat([tr, tr])
    assert len(cat) == 2 * len(tr) and torch.equal(cat.s[len(tr) :], tr.s)


def test_take_rows_is_indexing_the_concatenation():
    """`take_rows(parts, rows)` gives, field by field and in order, ``Transitions.cat(parts)`` at `rows`,
    with repeated rows, an empty part and a part no row falls in."""
    data = hand_data()
    tr, _ = recorded_transitions(index_states(data), data)
    half = Transitions(*(getattr(tr, f.name)[: len(tr) // 2] * 1 for f in dataclasses.fields(Transitions)))
    empty = Transitions(*(getattr(tr, f.name)[:0] for f in dataclasses.fields(Transitions)))
    gen = torch.Generator().manual_seed(3)
    for parts in ([tr], [tr, half], [half, empty, tr], [tr, empty]):
        whole = Transitions.cat(parts)
        for rows in (torch.randint(0, len(whole), (50,), generator=gen), torch.arange(len(tr)), torch.tensor([0, 0])):
            got = take_rows(parts, rows)
            for f in dataclasses.fields(Transitions):
                want = getattr(whole, f.name)[rows]
                assert getattr(got, f.name).dtype == want.dtype and torch.equal(getattr(got, f.name), want), f.name


# -- allowed actions -----------------------------------------------------------------


def test_allowed_actions_forward_only_and_not():
    phase = torch.tensor([0, 1, 2])
    ok = allowed_actions(phase, 3)
    assert ok.dtype == torch.bool and ok.shape == (3, 3)
    assert ok.tolist() == [[True, True, True], [False, True, True], [False, False, True]]
    assert allowed_actions(phase, 3, forward_only=False).tolist() == [[True] * 3] * 3
    assert allowed_actions(torch.tensor([3, 0]), 4).tolist() == [[False, False, False, True], [True] * 4]
    assert allowed_actions(torch.zeros(0, dtype=torch.long), 3).shape == (0, 3)


# -- D_explore -----------------------------------------------------------------------


def _explore(data, model, q, epsilon, seed, forward_only=True):
    states = index_states(data)
    d_gt, succ = recorded_transitions(states, data)
    g = torch.Generator().manual_seed(seed)
    return d_gt, succ, explore_transitions(model, q, d_gt, succ, epsilon, g, forward_only)


def test_explore_is_drawn_from_successful_sequences_only():
    data = hand_data()
    d_gt, succ, ex = _explore(data, StubRep(), tiny_q(), epsilon=1.0, seed=0)
    assert len(ex) == int(succ.sum()) == sum(n - 1 for n, s in zip(LENGTHS, SUCCESS) if s)
    assert torch.equal(ex.s, d_gt.s[succ]) and torch.equal(ex.phase, d_gt.phase[succ])
    failed = [i for i, s in enumerate(SUCCESS) if not s]
    assert not any(int(i) in failed for i in ex.s[:, 0].tolist())


def test_deviation_penalty_and_same_action_keeps_the_recorded_transition():
    data = hand_data()
    model = StubRep()
    n_same = n_diff = 0
    for seed in range(12):
        d_gt, succ, ex = _explore(data, model, tiny_q(seed=seed), epsilon=1.0, seed=seed)
        rec_a, rec_r, rec_s2, rec_done = d_gt.a[succ], d_gt.r[succ], d_gt.s2[succ], d_gt.done[succ]
        imagined = model.step(ex.s, ex.a)
        for k in range(len(ex)):
            if ex.a[k] == rec_a[k]:
                n_same += 1
                assert ex.r[k] == rec_r[k] and ex.done[k] == rec_done[k]
                assert torch.equal(ex.s2[k], rec_s2[k])
            else:
                n_diff += 1
                assert ex.r[k] == -1.0, "an action other than the recorded one must cost -1"
                assert ex.done[k] == 0.0
                assert torch.equal(ex.s2[k], imagined[k]), "the next state must come from model.step"
                assert ex.s2[k].tolist() == [100.0 + int(ex.a[k])] * 2
        assert (ex.a >= ex.phase).all(), "forward_only exploration chose a phase before the current one"
    assert n_same > 5 and n_diff > 5  # both branches exercised


def test_explore_greedy_part_follows_q_over_allowed_actions():
    data = hand_data()
    # Q prefers hold > rotate > stop: the greedy allowed choice is the current phase itself.
    d_gt, succ, ex = _explore(data, StubRep(), constant_q([3.0, 2.0, 1.0]), epsilon=0.0, seed=0)
    assert torch.equal(ex.a, ex.phase)
    deviates = ex.a != d_gt.a[succ]
    assert deviates.any() and (ex.r[deviates] == -1).all()
    # Q prefers stop: greedy always stops.
    _, _, ex = _explore(data, StubRep(), constant_q([0.0, 1.0, 5.0]), epsilon=0.0, seed=0)
    assert (ex.a == 2).all()


def test_explore_without_forward_only_may_go_back():
    data = hand_data()
    back = 0
    for seed in range(20):
        _, _, ex = _explore(data, StubRep(), tiny_q(), epsilon=1.0, seed=seed, forward_only=False)
        back += int((ex.a < ex.phase).sum())
    assert back > 0


# -- Bellman targets -----------------------------------------------------------------


def _q_by_hand(q: QNetwork, s: np.ndarray) -> np.ndarray:
    w1, b1 = q.net[0].weight.detach().numpy(), q.net[0].bias.detach().numpy()
    w2, b2 = q.net[2].weight.detach().numpy(), q.net[2].bias.detach().numpy()
    return np.maximum(s @ w1.T + b1, 0.0) @ w2.T + b2


@pytest.mark.parametrize("forward_only", [True, False])
def test_bellman_target_by_hand(forward_only):
    gamma = 0.8
    q_target = tiny_q(feature_dim=3, seed=4, hidden=6)
    rng = np.random.default_rng(1)
    a = [0, 1, 2, 1, 0, 0, 2, 1]
    phase = [0, 0, 1, 1, 2, 1, 2, 0]
    r = [0.0, -1.0, 1.0, 0.0, -1.0, 0.5, 1.0, 0.0]
    done = [0, 0, 1, 0, 0, 0, 1, 0]
    s2 = rng.normal(size=(len(a), 3)).astype(np.float32)
    tr = Transitions(
        s=torch.zeros(len(a), 3),
        a=torch.tensor(a),
        r=torch.tensor(r),
        s2=torch.from_numpy(s2),
        done=torch.tensor(done, dtype=torch.float32),
        phase=torch.tensor(phase),
    )
    got = bellman_targets(q_target, tr, gamma, forward_only=forward_only)
    qv = _q_by_hand(q_target, s2.astype(np.float64))
    for k in range(len(a)):
        next_phase = max(a[k], phase[k])  # the plan only moves forward
        allowed = range(next_phase, A) if forward_only else range(A)
        best = max(qv[k][j] for j in allowed)
        want = r[k] + gamma * (1 - done[k]) * best
        assert math.isclose(float(got[k]), want, rel_tol=1e-5, abs_tol=1e-5), (k, float(got[k]), want)
    assert not got.requires_grad


def test_bellman_target_of_a_terminal_transition_is_its_reward():
    q = constant_q([7.0, 8.0, 9.0], feature_dim=1)
    tr = Transitions(
        s=torch.zeros(2, 1),
        a=torch.tensor([2, 0]),
        r=torch.tensor([1.0, -1.0]),
        s2=torch.zeros(2, 1),
        done=torch.tensor([1.0, 0.0]),
        phase=torch.tensor([1, 0]),
    )
    assert bellman_targets(q, tr, 0.5).tolist() == [1.0, -1.0 + 0.5 * 9.0]


@pytest.mark.parametrize("forward_only", [True, False])
def test_double_dqn_target_scores_the_online_networks_choice_with_the_target_network(forward_only):
    """van Hasselt et al.'s target by hand: argmax of the online values over the allowed actions,
    then the target network's value of that action; it differs from the max where they disagree."""
    online = torch.tensor([[5.0, 1.0, 2.0], [0.0, 3.0, 1.0], [9.0, 0.0, 4.0]])
    target = torch.tensor([[1.0, 7.0, 3.0], [2.0, 4.0, 6.0], [8.0, 5.0, 0.5]])
    tr = Transitions(
        s=torch.zeros(3, 1),
        a=torch.tensor([0, 1, 2]),
        r=torch.tensor([0.0, 0.5, -1.0]),
        s2=torch.zeros(3, 1),
        done=torch.tensor([0.0, 0.0, 0.0]),
        phase=torch.tensor([0, 0, 1]),
    )
    got = qlearn.td_targets(target, tr, 0.5, forward_only, select_values=online)
    want = []
    for k in range(3):
        allowed = range(max(int(tr.a[k]), int(tr.phase[k])), 3) if forward_only else range(3)
        pick = max(allowed, key=lambda j: online[k, j])
        want.append(float(tr.r[k]) + 0.5 * float(target[k, pick]))
    assert got.tolist() == want
    plain = qlearn.td_targets(target, tr, 0.5, forward_only)
    assert (got <= plain).all() and (got < plain).any()  # never above the max, here below it


def test_dqn_loss_with_double_targets_by_member():
    data = hand_data()
    d_gt, _ = recorded_transitions(index_states(data).nan_to_num(0.0), data)
    cfg = QConfig(batch_size=4, gamma=0.9, double=True)
    q = QEnsemble.of([tiny_q(seed=m) for m in range(2)])
    q_target = QEnsemble.of([tiny_q(seed=10 + m) for m in range(2)])
    loss = qlearn.dqn_loss(q, q_target, d_gt, cfg, torch.Generator().manual_seed(5))
    gen = torch.Generator().manual_seed(5)
    total = torch.zeros(())
    for net, target_net in zip(q.members, q_target.members):
        idx = torch.randint(0, len(d_gt), (cfg.batch_size,), generator=gen)
        batch = Transitions(*(getattr(d_gt, f.name)[idx] for f in dataclasses.fields(Transitions)))
        with torch.no_grad():
            target = qlearn.td_targets(target_net(batch.s2), batch, cfg.gamma, select_values=net(batch.s2))
        pred = net(batch.s).gather(1, batch.a[:, None]).squeeze(1)
        total = total + ((target - pred) ** 2).mean()
    assert torch.allclose(loss, total / 2, atol=1e-6)
    plain = qlearn.dqn_loss(q, q_target, d_gt, dataclasses.replace(cfg, double=False), torch.Generator().manual_seed(5))
    assert not torch.equal(loss, plain)


# -- train_q ---------------------------------------------------------------------------


def random_data(n: int = 8, t: int = 12, seed: int = 0) -> HapticDataset:
    rng = np.random.default_rng(seed)
    lengths = rng.integers(4, t + 1, n)
    obs, acts, rews = [], [], []
    for n_i in lengths:
        obs.append(np.tanh(rng.normal(size=(n_i, D)).cumsum(0) * 0.3).astype(np.float32))
        hold, stop = sorted(rng.choice(np.arange(1, n_i), 2, replace=False))
        a = np.zeros(n_i, np.int64)
        a[hold:] = 1
        a[stop:] = 2
        acts.append(a)
        r = np.zeros(n_i, np.int64)
        r[-1] = rng.choice([-1, 1])
        rews.append(r)
    success = np.array([r[-1] == 1 for r in rews])
    success[0], success[1] = True, False
    return HapticDataset.from_arrays(obs, acts, rews, success=success, n_actions=A)


def tiny_pomdp(seed: int = 0) -> HapticPOMDP:
    return HapticPOMDP(D, A, latent_dim=3, hidden_dim=8, action_hidden_dim=2, seed=seed)


SMALL = QConfig(
    iterations=4, updates_per_iteration=2, batch_size=16, hidden=8, resample_every=2, target_every=2, seed=0
)


def test_train_q_is_deterministic_for_a_seed_and_differs_for_another():
    data, model = random_data(), tiny_pomdp()
    before = {k: v.clone() for k, v in model.state_dict().items()}
    rng_state = torch.get_rng_state()
    q1, h1 = train_q(model, data, config=SMALL, progress=False)
    q2, h2 = train_q(model, data, config=SMALL, progress=False)
    q3, h3 = train_q(model, data, config=dataclasses.replace(SMALL, seed=1), progress=False)
    assert torch.equal(torch.get_rng_state(), rng_state), "train_q touched the global RNG"
    for k, v in q1.state_dict().items():
        assert torch.equal(v, q2.state_dict()[k]), k
    assert h1 == h2
    assert any(not torch.equal(v, q3.state_dict()[k]) for k, v in q1.state_dict().items())
    assert h1["loss"] != h3["loss"]
    for k, v in model.state_dict().items():  # the representation is frozen
        assert torch.equal(v, before[k]), k
    assert not q1.training
    assert set(h1) >= {"loss", "mean_q", "n_gt", "n_explore"}
    assert all(len(v) == SMALL.iterations for v in h1.values())
    assert all(math.isfinite(x) for x in h1["loss"] + h1["mean_q"])


@pytest.mark.parametrize("watched", [None, 7])
def test_the_mean_q_curve_is_the_mean_best_value_over_the_recorded_transitions(monkeypatch, watched):
    """``mean_q`` after the last iteration: ``max_a Q(s, a)`` over the allowed actions, averaged over D_gt
    (every transition when D_gt is small; every k-th with k = len // MEAN_Q_TRANSITIONS otherwise)."""
    if watched is not None:
        monkeypatch.setattr(qlearn, "MEAN_Q_TRANSITIONS", watched)
    data, model = random_data(), tiny_pomdp()
    cfg = dataclasses.replace(SMALL, sample_states=False, explore=False)  # D_gt's states: the posterior means
    q, hist = train_q(model, data, explore=False, config=cfg, progress=False)
    with torch.no_grad():
        d_gt, _ = recorded_transitions(model.features(as_obs(data.obs), as_actions(data.actions)), data)
        best = q(d_gt.s).masked_fill(~allowed_actions(d_gt.phase, 3), -torch.inf).max(dim=1).values
    k = 1 if watched is None else len(d_gt) // watched
    assert k > 1 or watched is None
    assert hist["mean_q"][-1] == pytest.approx(float(best[::k].mean()), rel=1e-5)


def test_train_q_restores_the_model_mode():
    data, model = random_data(), tiny_pomdp()
    model.train()
    train_q(model, data, config=dataclasses.replace(SMALL, iterations=1), progress=False)
    assert model.training
    model.eval()
    train_q(model, data, config=dataclasses.replace(SMALL, iterations=1), progress=False)
    assert not model.training


def test_train_q_explore_sizes_follow_the_successful_transitions():
    data = random_data()
    n_gt = int((data.lengths - 1).sum())
    n_succ = int((data.lengths[data.success] - 1).sum())
    _, hist = train_q(StubRep(), data, explore=True, config=SMALL, progress=False)
    assert hist["n_gt"] == [n_gt] * SMALL.iterations
    assert hist["n_explore"] == [n_succ] * SMALL.iterations


def test_train_q_without_exploration_never_builds_d_explore(monkeypatch):
    data = random_data()

    def boom(*args, **kwargs):
        raise AssertionError("explore_transitions called with explore=False")

    monkeypatch.setattr(qlearn, "explore_transitions", boom)
    model = StubRep()
    _, hist = train_q(model, data, explore=False, config=SMALL, progress=False)
    assert hist["n_explore"] == [0] * SMALL.iterations
    assert model.calls == 0, "model.step (the imagined transition) used without exploration"
    # ... and the `explore` argument wins over the config field
    with pytest.raises(AssertionError, match="explore=False"):
        train_q(model, data, explore=True, config=dataclasses.replace(SMALL, explore=False), progress=False)


def test_train_q_explore_needs_a_successful_sequence():
    data = random_data()
    failed = data[np.flatnonzero(~data.success)]
    with pytest.raises(ValueError, match="successful"):
        train_q(StubRep(), failed, explore=True, config=SMALL, progress=False)
    q, hist = train_q(StubRep(), failed, explore=False, config=SMALL, progress=False)
    assert hist["n_explore"] == [0] * SMALL.iterations and isinstance(q, QNetwork)


def one_step_episodes() -> HapticDataset:
    """Two one-step episodes: from o = +e_0 stopping succeeds (r_1 = 1), from -e_0 rotating fails (-1)."""
    obs = [np.array([[1, 0, 0, 0], [0, 0, 0, 0]], np.float32), np.array([[-1, 0, 0, 0], [0, 0, 0, 0]], np.float32)]
    actions, rewards = [np.array([0, 2]), np.array([0, 1])], [np.array([0, 1]), np.array([0, -1])]
    return HapticDataset.from_arrays(obs, actions, rewards, success=np.array([True, False]), n_actions=A)


def test_train_q_regresses_q_of_the_taken_action_to_the_terminal_reward():
    """One-step episodes: Q(s_0, a_1) must converge to r_1 (done), the other actions are untouched targets."""
    data = one_step_episodes()
    cfg = QConfig(iterations=100, updates_per_iteration=4, batch_size=2, hidden=16, lr=1e-2, seed=0)
    q, hist = train_q(StubRep(), data, explore=False, config=cfg, progress=False)
    with torch.no_grad():
        qv = q(torch.tensor([[1.0, 0.0], [-1.0, 0.0]]))
    assert abs(float(qv[0, 2]) - 1.0) < 0.05 and abs(float(qv[1, 1]) + 1.0) < 0.05, qv
    assert hist["loss"][-1] < 1e-2


@pytest.mark.parametrize(
    "field,value",
    [
        ("iterations", 0),
        ("updates_per_iteration", 0),
        ("batch_size", 0),
        ("hidden", 0),
        ("target_every", 0),
        ("resample_every", 0),
        ("iterations", -3),
        ("gamma", 1.0),
        ("gamma", -0.1),
        ("gamma", float("nan")),
        ("epsilon", 1.5),
        ("epsilon", -0.1),
        ("epsilon", float("nan")),
    ],
)
def test_qconfig_validate_rejects_bad_values(field, value):
    cfg = dataclasses.replace(QConfig(), **{field: value})
    with pytest.raises(ValueError, match=field):
        cfg.validate()
    with pytest.raises(ValueError, match=field):  # train_q validates before doing any work
        train_q(StubRep(), random_data(), config=cfg, progress=False)


@pytest.mark.parametrize("value", [0.0, -1e-3, float("nan")])
def test_qconfig_validate_rejects_a_bad_learning_rate(value):
    with pytest.raises(ValueError, match="lr"):
        QConfig(lr=value).validate()


def test_qconfig_defaults_are_valid():
    QConfig().validate()
    QConfig(gamma=0.0, epsilon=0.0).validate()
    QConfig(epsilon=1.0).validate()


# -- save_q / load_q -------------------------------------------------------------------


def test_save_load_round_trip(tmp_path):
    q = tiny_q(feature_dim=3, seed=2, hidden=7)
    path = save_q(q, tmp_path / "sub" / "q.pt")
    assert path.exists() and not list(path.parent.glob("*.tmp"))
    back = load_q(path)
    assert isinstance(back, QNetwork) and back.config == q.config == {"feature_dim": 3, "n_actions": 3, "hidden": 7}
    assert not back.training
    for k, v in q.state_dict().items():
        assert torch.equal(v, back.state_dict()[k])
    x = torch.randn(5, 3)
    assert torch.equal(q(x), back(x))


def test_save_q_refuses_to_overwrite(tmp_path):
    path = save_q(tiny_q(seed=0), tmp_path / "q.pt")
    before = path.read_bytes()
    with pytest.raises(FileExistsError):
        save_q(tiny_q(seed=1), path)
    assert path.read_bytes() == before
    save_q(tiny_q(seed=1), path, overwrite=True)
    assert torch.equal(load_q(path).net[0].weight, tiny_q(seed=1).net[0].weight)


def _corrupt(path):
    blob = path.read_bytes()
    path.write_bytes(blob[: len(blob) // 2])


def _write_bad(path, kind):
    """Write one kind of file that is not a usable Q-network checkpoint."""
    if kind == "truncated":
        save_q(tiny_q(), path)
        _corrupt(path)
    elif kind == "garbage":
        path.write_bytes(bytes(range(256)) * 8)
    elif kind == "text":
        path.write_text("not a checkpoint\n")
    elif kind == "foreign_dict":
        torch.save({"weights": torch.zeros(3)}, path)
    elif kind == "list":
        torch.save([1, 2, 3], path)
    elif kind == "model_checkpoint":
        save_checkpoint(tiny_pomdp(), path)
    elif kind == "wrong_shapes":
        q = tiny_q(hidden=5)
        torch.save(
            {
                "kind": "QNetwork",
                "config": {"feature_dim": 2, "n_actions": 3, "hidden": 9},
                "state_dict": q.state_dict(),
            },
            path,
        )
    else:
        raise ValueError(kind)


@pytest.mark.parametrize(
    "kind", ["truncated", "garbage", "text", "foreign_dict", "list", "model_checkpoint", "wrong_shapes"]
)
def test_load_q_gives_a_clear_error_on_a_bad_file(tmp_path, kind):
    path = tmp_path / "q.pt"
    _write_bad(path, kind)
    with pytest.raises(ValueError) as err:
        load_q(path)
    msg = str(err.value)
    assert str(path) in msg and "Q-network" in msg


@pytest.mark.parametrize("kind", ["truncated", "foreign_dict", "garbage", "text"])
def test_load_q_error_is_one_line_without_unsafe_advice(tmp_path, kind):
    path = tmp_path / "q.pt"
    _write_bad(path, kind)
    with pytest.raises(ValueError) as err:
        load_q(path)
    msg = str(err.value)
    assert "\n" not in msg
    assert "weights_only` set to `False`" not in msg and "weights_only=False" not in msg


def test_load_q_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_q(tmp_path / "nope.pt")


def test_train_q_without_any_transition_gives_a_clear_error():
    ds = HapticDataset.from_arrays(
        [np.zeros((1, D), np.float32)] * 3,
        [np.zeros(1, np.int64)] * 3,
        success=np.array([True, True, False]),
        n_actions=A,
    )
    with pytest.raises(ValueError, match="transition"):
        train_q(StubRep(), ds, config=SMALL, progress=False)


@pytest.mark.parametrize("sample_states", [True, False])
def test_train_q_draws_states_as_configured_every_resample_period(sample_states):
    calls = []

    class Spy(StubRep):
        def features(self, obs, actions, sample=False, generator=None):
            calls.append((sample, generator is not None))
            return super().features(obs, actions, sample, generator)

    cfg = dataclasses.replace(SMALL, iterations=5, resample_every=2, sample_states=sample_states)
    train_q(Spy(), random_data(), config=cfg, progress=False)
    assert calls == [(sample_states, True)] * 3  # iterations 0, 2, 4
    assert QConfig().sample_states is True  # the paper's reparameterised states by default


# -- the documented departures from Algorithm 1 ------------------------------------------------------


class RewardStub(StubRep):
    """StubRep with a reward head: E[r | s] = tanh(first feature - 100.5)."""

    def expected_reward(self, state):
        return torch.tanh(state[..., 0] - 100.5)


def test_model_reward_and_terminal_deviations():
    data = hand_data()
    states = index_states(data)
    d_gt, succ = recorded_transitions(states, data)
    model = RewardStub()
    n_diff = 0
    for seed in range(8):
        ex = explore_transitions(
            model,
            tiny_q(seed=seed),
            d_gt,
            succ,
            1.0,
            torch.Generator().manual_seed(seed),
            imagined_reward="model",
            deviation_done=True,
        )
        rec_a, rec_r, rec_done = d_gt.a[succ], d_gt.r[succ], d_gt.done[succ]
        dev = ex.a != rec_a
        n_diff += int(dev.sum())
        want = torch.tanh(100.0 + ex.a.float() - 100.5)  # the reward head at model.step(s, a)
        torch.testing.assert_close(ex.r[dev], want[dev])
        assert (ex.done[dev] == 1.0).all()
        assert torch.equal(ex.r[~dev], rec_r[~dev]) and torch.equal(ex.done[~dev], rec_done[~dev])
    assert n_diff > 5


def test_explore_from_all_sequences_and_the_checks_of_the_options():
    data = hand_data()
    hist = train_q(StubRep(), data, config=QConfig(iterations=2, explore_from="all"), progress=False)[1]
    assert hist["n_explore"][0] == hist["n_gt"][0] == sum(n - 1 for n in LENGTHS)
    with pytest.raises(ValueError, match="reward head"):
        train_q(StubRep(), data, config=QConfig(iterations=1, imagined_reward="model"), progress=False)
    q, _ = train_q(RewardStub(), data, config=QConfig(iterations=2, imagined_reward="model"), progress=False)
    assert q.feature_dim == 2
    for field, value in (("explore_from", "failures"), ("imagined_reward", "oracle")):
        with pytest.raises(ValueError, match=field):
            dataclasses.replace(QConfig(), **{field: value}).validate()


def test_failed_stops_are_the_turning_steps_before_a_stop_that_failed_after_it():
    """`explore_from="failed_stops"` starts only where a stop is known from the rewards to fail."""
    actions = [[0, 1, 1, 1, 2, 2], [0, 1, 1, 1, 2, 2, 2], [0, 1, 1, 1], [0, 1, 1, 2, 2]]
    rewards = [[0, 0, 0, 0, 0, 1], [0, 0, 0, 0, 0, 0, -1], [0, 0, 0, -1], [0, 0, 0, -1, -1]]
    # a success; a stop that failed after it (too soon); a failure while turning; a failure at the stop
    data = HapticDataset.from_arrays(
        [np.zeros((len(a), D), np.float32) for a in actions],
        [np.array(a) for a in actions],
        [np.array(r) for r in rewards],
        success=np.array([True, False, False, False]),
        n_actions=A,
    )
    d_gt, _ = recorded_transitions(index_states(data), data)
    starts = failed_stop_starts(data)
    assert starts.shape == (len(d_gt),)
    assert d_gt.s[starts].tolist() == [[1.0, 1.0], [1.0, 2.0]]  # (sequence, step): a_t = a_t+1 = rotate
    hist = train_q(StubRep(), data, config=QConfig(iterations=1, explore_from="failed_stops"), progress=False)[1]
    assert hist["n_explore"][0] == 2
    # explore_margin: the success's last 2 turning steps before its stop (frame 4) are left out
    assert d_gt.s[near_successful_stops(data, 2)].tolist() == [[0.0, 1.0], [0.0, 2.0]]
    hist = train_q(StubRep(), data, config=QConfig(iterations=1, explore_margin=2), progress=False)[1]
    assert hist["n_explore"][0] == len(actions[0]) - 1 - 2
    with pytest.raises(ValueError, match="explore_margin"):
        QConfig(explore_margin=-1).validate()
    # both: the success's turning steps but the last 2, and the failed stop's two
    both = QConfig(iterations=1, explore_from="success+failed_stops", explore_margin=2)
    hist = train_q(StubRep(), data, config=both, progress=False)[1]
    assert hist["n_explore"][0] == len(actions[0]) - 1 - 2 + 2


# -- ensembles -----------------------------------------------------------------------------------


def test_an_ensemble_averages_members_trained_with_their_own_seeds(tmp_path):
    model, data = tiny_pomdp(), hand_data()
    ens, hist = train_q(model, data, config=dataclasses.replace(SMALL, ensemble=3), progress=False)
    assert isinstance(ens, QEnsemble) and ens.size == 3 and len(hist["members"]) == 3
    singles = [
        train_q(model, data, config=dataclasses.replace(SMALL, seed=SMALL.seed + 1000 * m), progress=False)[0]
        for m in range(3)
    ]
    s = torch.randn(7, model.feature_dim)
    with torch.no_grad():
        for member, single in zip(ens.members, singles):
            assert torch.equal(member(s), single(s))  # member m is exactly the run of seed + 1000 m
        assert torch.allclose(ens(s), torch.stack([q(s) for q in singles]).mean(0))
        assert not torch.equal(singles[0](s), singles[1](s))
    # ensemble=1 is the single network, unchanged
    one, _ = train_q(model, data, config=dataclasses.replace(SMALL, ensemble=1), progress=False)
    assert isinstance(one, QNetwork) and torch.equal(one(s), singles[0](s))
    # it saves, loads and drives a policy like a single network
    back = load_q(save_q(ens, tmp_path / "q.pt"))
    assert isinstance(back, QEnsemble) and torch.equal(back(s), ens(s))
    policy = LatentQPolicy(model, back, hold_steps=1)
    policy.reset(2)
    assert policy.act(np.zeros((2, model.obs_dim), np.float32)).shape == (2,)


@pytest.mark.parametrize("training", ["independent", "joint"])
def test_a_pessimistic_ensemble_acts_on_the_lower_bound_of_the_same_members(tmp_path, training):
    """``pessimism`` changes what the trained ensemble returns, never how its members are trained."""
    model, data = tiny_pomdp(), hand_data()
    cfg = dataclasses.replace(SMALL, ensemble=3, ensemble_training=training)
    plain, _ = train_q(model, data, config=cfg, progress=False)
    low, _ = train_q(model, data, config=dataclasses.replace(cfg, pessimism=1.5), progress=False)
    s = torch.randn(6, model.feature_dim)
    with torch.no_grad():
        each = plain.each(s)
        assert torch.equal(low.each(s), each)  # the same members
        mean = each.mean(0)
        std = ((each - mean) ** 2).mean(0).sqrt()  # the members' spread, not Bessel-corrected
        assert torch.allclose(low(s), mean - 1.5 * std, atol=1e-6)
        assert torch.allclose(plain(s), mean, atol=1e-6)
        back = load_q(save_q(low, tmp_path / "q.pt"))
        assert back.pessimism == 1.5 and torch.equal(back(s), low(s))


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_bad_pessimism_is_refused(bad):
    with pytest.raises(ValueError, match="pessimism"):
        dataclasses.replace(SMALL, ensemble=3, pessimism=bad).validate()
    with pytest.raises(ValueError, match="pessimism"):
        QEnsemble(4, 3, 8, size=2, pessimism=bad)
    with pytest.raises(ValueError, match="ensemble"):  # one network has no spread
        dataclasses.replace(SMALL, ensemble=1, pessimism=1.0).validate()


@pytest.mark.parametrize("size", [0, -1])
def test_bad_ensemble_sizes_are_refused(size):
    with pytest.raises(ValueError, match="ensemble"):
        dataclasses.replace(SMALL, ensemble=size).validate()
    with pytest.raises(ValueError, match="QEnsemble: size must be a positive integer"):
        QEnsemble(4, 3, 8, size=size)


def test_a_jointly_trained_ensemble_regresses_every_member_to_the_terminal_reward():
    """Joint training: every member (its own init, minibatches, target) converges on the one-step problem."""
    data = one_step_episodes()
    cfg = QConfig(
        iterations=100,
        updates_per_iteration=4,
        batch_size=2,
        hidden=16,
        lr=1e-2,
        seed=0,
        ensemble=3,
        ensemble_training="joint",
    )
    q, hist = train_q(StubRep(), data, explore=False, config=cfg, progress=False)
    assert isinstance(q, QEnsemble) and q.size == 3 and "members" not in hist
    with torch.no_grad():
        each = q.each(torch.tensor([[1.0, 0.0], [-1.0, 0.0]]))
    assert each.shape == (3, 2, A)
    for qv in each:
        assert abs(float(qv[0, 2]) - 1.0) < 0.05 and abs(float(qv[1, 1]) + 1.0) < 0.05, qv
    assert hist["loss"][-1] < 1e-2


def test_joint_ensemble_members_start_as_the_independent_ones_and_differ_after():
    model, data = tiny_pomdp(), hand_data()
    joint = dataclasses.replace(SMALL, ensemble=3, ensemble_training="joint")
    untrained = dataclasses.replace(joint, iterations=1, lr=1e-12)
    q0, _ = train_q(model, data, config=untrained, progress=False)
    singles = [
        train_q(
            model,
            data,
            config=dataclasses.replace(SMALL, iterations=1, lr=1e-12, seed=SMALL.seed + 1000 * m),
            progress=False,
        )[0]
        for m in range(3)
    ]
    s = torch.randn(7, model.feature_dim)
    with torch.no_grad():
        for member, single in zip(q0.members, singles):
            assert torch.allclose(member(s), single(s), atol=1e-6)  # same initial weights
    a, hist = train_q(model, data, config=joint, progress=False)
    b, _ = train_q(model, data, config=joint, progress=False)
    c, _ = train_q(model, data, config=dataclasses.replace(joint, seed=SMALL.seed + 1), progress=False)
    with torch.no_grad():
        assert torch.equal(a(s), b(s))  # deterministic for a seed
        assert not torch.equal(a(s), c(s))
        each = a.each(s)
        assert not torch.equal(each[0], each[1])  # members are distinct estimates
        assert torch.allclose(a(s), each.mean(0))
    assert len(hist["loss"]) == joint.iterations
    with pytest.raises(ValueError, match="ensemble_training"):
        dataclasses.replace(SMALL, ensemble_training="shared").validate()


@pytest.mark.parametrize("model_name", ["ours", "lstm"])
def test_the_feature_sampler_draws_what_features_draws(model_name):
    """Q-learning encodes its sequences once (`feature_sampler`); every draw must equal `features`."""
    from haptic_click.models import LSTMPredictor

    rng = np.random.default_rng(0)
    obs = torch.as_tensor(rng.normal(size=(3, 7, 4)), dtype=torch.float32)
    acts = torch.as_tensor(rng.integers(0, A, size=(3, 7)))
    cls = HapticPOMDP if model_name == "ours" else LSTMPredictor
    model = cls(4, A, hidden_dim=8, seed=0).eval()
    g_ref, g_new = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    with torch.no_grad():
        draw = model.feature_sampler(obs, acts)
        for sample in (True, True, False):
            expect = model.features(obs, acts, sample=sample, generator=g_ref)
            assert torch.equal(draw(sample, g_new), expect)
    if model_name == "ours":  # the draws are samples: two of them differ
        assert not torch.equal(draw(True, g_new), draw(True, g_new))
    else:  # deterministic features draw no randomness
        assert torch.equal(g_new.get_state(), g_ref.get_state())


# -- the ensemble's batched evaluation ---------------------------------------------


def test_stacked_values_are_each_network_on_its_own_states_with_its_own_gradients():
    from haptic_click.models.qnetwork import stacked_values

    nets = [tiny_q(feature_dim=3, seed=m, hidden=6) for m in range(4)]
    s = torch.randn(4, 9, 3)
    out = stacked_values(nets, s)
    ref = torch.stack([net(s[m]) for m, net in enumerate(nets)])
    assert out.shape == (4, 9, A) and torch.equal(out, ref)
    weights = torch.randn(4, 9, A)
    grads = torch.autograd.grad((out * weights).sum(), [p for net in nets for p in net.parameters()])
    ref_grads = torch.autograd.grad((ref * weights).sum(), [p for net in nets for p in net.parameters()])
    for g, r in zip(grads, ref_grads):
        assert torch.allclose(g, r, atol=1e-6)
    one = stacked_values(nets[:1], s[:1])
    assert torch.equal(one, nets[0](s[0])[None])


def test_an_ensembles_each_and_its_minibatch_path_agree_on_any_leading_shape():
    """`each` (member by member, on shared states) and `stacked_values` (what `dqn_loss` uses) give the same values."""
    from haptic_click.models.qnetwork import stacked_values

    q = QEnsemble(3, A, 6, size=3)
    for shape in [(3,), (5, 3), (2, 4, 3)]:
        s = torch.randn(*shape)
        flat = s.reshape(1, -1, 3).expand(3, -1, -1)
        want = stacked_values(q.networks, flat).reshape(3, *shape[:-1], A)
        assert q.each(s).shape == (3, *shape[:-1], A) and torch.allclose(q.each(s), want, atol=1e-6)
        assert torch.allclose(q(s), want.mean(0), atol=1e-6)
    assert q.networks == list(q.members)
    single = tiny_q()
    assert single.networks == [single]


def test_dqn_loss_of_an_ensemble_is_the_mean_of_each_members_own_minibatch_loss():
    """The batched loss against the member-by-member definition: same minibatches, same targets, same number."""
    data = hand_data()
    d_gt, _ = recorded_transitions(index_states(data).nan_to_num(0.0), data)
    cfg = QConfig(batch_size=4, gamma=0.9)
    q = QEnsemble.of([tiny_q(seed=m) for m in range(3)])
    q_target = QEnsemble.of([tiny_q(seed=10 + m) for m in range(3)])
    loss = qlearn.dqn_loss(q, q_target, d_gt, cfg, torch.Generator().manual_seed(5))
    gen = torch.Generator().manual_seed(5)
    total = torch.zeros(())
    for net, target_net in zip(q.members, q_target.members):
        idx = torch.randint(0, len(d_gt), (cfg.batch_size,), generator=gen)
        batch = Transitions(*(getattr(d_gt, f.name)[idx] for f in dataclasses.fields(Transitions)))
        target = bellman_targets(target_net, batch, cfg.gamma)
        pred = net(batch.s).gather(1, batch.a[:, None]).squeeze(1)
        total = total + ((target - pred) ** 2).mean()
    assert torch.equal(loss, total / 3)


def test_allowed_actions_of_a_grid_of_phases():
    phase = torch.tensor([[0, 2], [1, 1]])
    ok = allowed_actions(phase, 3)
    assert ok.shape == (2, 2, 3)
    assert torch.equal(ok[0, 1], allowed_actions(torch.tensor([2]), 3)[0])
    assert allowed_actions(phase, 3, forward_only=False).all() and allowed_actions(phase, 3, False).shape == (2, 2, 3)
