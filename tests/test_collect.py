"""Tests for `collect` (the chance-controller datasets) and the seed streams."""

import numpy as np
import pytest

from haptic_click.data import HapticDataset
from haptic_click.sim.batch import TRUTH_STEP_KEYS, BatchSim
from haptic_click.data import collect
from haptic_click.sim.knobs import KNOBS
from haptic_click.sim.physics import FAILURES
from haptic_click.sim.episodes import BATCH_MIN, next_batch
from haptic_click.sim.seeding import PURPOSES, episode_seeds

KNOB_NAMES = sorted(KNOBS)
STEP_DTYPES = {
    "knob_angle": np.float32,
    "gripper_angle": np.float32,
    "contact_torque": np.float32,
    "click": np.bool_,
    "slip": np.bool_,
    "wall": np.bool_,
}

_CACHE = {}


def collected(knob, seed=0):
    """collect(knob, 5, 5, seed) once per test session (a fresh call each for identity tests)."""
    if (knob, seed) not in _CACHE:
        _CACHE[knob, seed] = collect(knob, 5, 5, seed=seed, progress=False)
    return _CACHE[knob, seed]


def arrays_of(ds):
    out = {k: getattr(ds, k) for k in ("obs", "actions", "rewards", "lengths", "success")}
    out.update({f"truth/{k}": v for k, v in ds.truth.items()})
    return out


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_exactly_five_successes_and_five_failures(knob):
    ds = collected(knob)
    assert isinstance(ds, HapticDataset) and len(ds) == 10
    assert ds.success.sum() == 5 and (~ds.success).sum() == 5
    fail = ds.truth["failure"]
    assert np.all(fail[ds.success] == "")
    assert all(f in FAILURES for f in fail[~ds.success])
    assert ds.meta["knob"] == knob and ds.meta["seed"] == 0
    assert ds.obs.dtype == np.float32 and ds.obs.shape[2] == 44
    assert np.abs(ds.obs).max() <= 1.0
    last = ds.rewards[np.arange(10), ds.lengths - 1]
    assert np.array_equal(last, np.where(ds.success, 1, -1))
    # kept in episode order, each episode once
    assert np.all(np.diff(ds.truth["episode"]) > 0)


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_same_seed_is_bit_identical_and_other_seed_differs(knob):
    a, b = collected(knob), collect(knob, 5, 5, seed=0, progress=False)
    xa, xb = arrays_of(a), arrays_of(b)
    assert xa.keys() == xb.keys()
    for k in xa:
        assert xa[k].dtype == xb[k].dtype and xa[k].shape == xb[k].shape, k
        assert xa[k].tobytes() == xb[k].tobytes(), k
    assert a.meta == b.meta
    c = collected(knob, seed=1)
    assert c.obs.shape != a.obs.shape or c.obs.tobytes() != a.obs.tobytes()
    n = min(a.obs.shape[1], c.obs.shape[1])
    assert not np.array_equal(a.obs[:, :n], c.obs[:, :n])
    assert not np.array_equal(a.truth["knob_angle"][:, :n], c.truth["knob_angle"][:, :n])


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_truth_keys_and_shapes(knob):
    ds = collected(knob)
    N, T = ds.actions.shape
    for k, dtype in STEP_DTYPES.items():
        assert ds.truth[k].shape == (N, T) and ds.truth[k].dtype == dtype, k
        assert not ds.truth[k][~ds.mask].any(), k  # padding is zero
    assert set(TRUTH_STEP_KEYS) == set(STEP_DTYPES)
    assert ds.truth["click_step"].shape == (N,) and ds.truth["click_step"].dtype == np.int64
    assert ds.truth["failure"].shape == (N,) and ds.truth["failure"].dtype.kind == "U"
    # the click event of the per-step truth sits at click_step
    for i in range(N):
        clicks = np.flatnonzero(ds.truth["click"][i])
        assert clicks.tolist() == ([ds.truth["click_step"][i]] if ds.truth["click_step"][i] >= 0 else [])
    assert np.all(ds.truth["click_step"][ds.success] >= 0)


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_episodes_replay_from_their_seed_stream(knob):
    # every kept episode is the simulator's episode of its "collect" seed, under its actions
    ds = collected(knob)
    for i in range(len(ds)):
        e, L = int(ds.truth["episode"][i]), int(ds.lengths[i])
        sim = BatchSim(knob, episode_seeds(0, "collect", e, e + 1))
        obs = [sim.reset()[0]]
        rew = [0]
        for t in range(1, L):
            o, r, term, trunc = sim.step(ds.actions[i, t : t + 1])
            obs.append(o[0]), rew.append(int(r[0]))
            assert bool(term[0] or trunc[0]) == (t == L - 1)
        assert np.stack(obs).tobytes() == ds.obs[i, :L].tobytes()
        assert rew == ds.rewards[i, :L].tolist()
        assert bool(sim.success[0]) == bool(ds.success[i])
        assert (sim.failure[0] or "") == ds.truth["failure"][i]
    assert ds.actions[:, 0].tolist() == [0] * len(ds) and ds.rewards[:, 0].tolist() == [0] * len(ds)


def test_the_data_does_not_depend_on_the_batch_schedule():
    """Batches of 7 (many, the last ones partly unused) keep the same episodes as the adaptive default."""
    a, b = collect("fan", 6, 4, seed=3, progress=False), collect("fan", 6, 4, seed=3, batch_size=7, progress=False)
    xa, xb = arrays_of(a), arrays_of(b)
    assert xa.keys() == xb.keys()
    assert all(np.array_equal(xa[k], xb[k]) for k in xa)
    assert b.meta["episodes_run"] % 7 == 0  # every batch was 7: batch_size caps the sizing


def test_next_batch_runs_what_is_still_missing():
    want = {True: 100, False: 100}
    assert next_batch({True: 0, False: 0}, {True: 0, False: 0}, want, 256) == 200  # none kept unrun
    assert next_batch({True: 0, False: 0}, {True: 0, False: 0}, {True: 900, False: 0}, 256) == 256
    # 60 of 200 succeeded: 40 more successes at (60 + 1) / 202 need 1.2 * 40 * 202 / 61 = 159 episodes
    assert next_batch({True: 60, False: 140}, {True: 60, False: 100}, want, 256) == 159
    assert next_batch({True: 99, False: 140}, {True: 99, False: 100}, want, 256) == BATCH_MIN
    assert next_batch({True: 0, False: 200}, {True: 0, False: 100}, want, 256) == 256  # capped
    with pytest.raises(ValueError, match="batch_size"):
        collect("stirrer", 1, 1, batch_size=0, progress=False)


def test_only_successes_or_only_failures():
    s = collect("speaker", 3, 0, seed=2, progress=False)
    f = collect("speaker", 0, 3, seed=2, progress=False)
    assert s.success.all() and len(s) == 3
    assert not f.success.any() and len(f) == 3


def test_collect_argument_errors():
    with pytest.raises(ValueError):
        collect("stirrer", 0, 0, progress=False)
    with pytest.raises(ValueError):
        collect("stirrer", -1, 3, progress=False)
    with pytest.raises(ValueError):
        collect("nope", 1, 1, progress=False)
    with pytest.raises(RuntimeError):  # cannot find that many successes in 64 episodes
        collect("stirrer", 1000, 0, batch_size=64, max_episodes=64, progress=False)


def test_dataset_round_trips_through_a_file(tmp_path):
    ds = collected("fan")
    back = HapticDataset.load(ds.save(tmp_path / "fan.npz"))
    xa, xb = arrays_of(ds), arrays_of(back)
    assert xa.keys() == xb.keys()
    assert all(np.array_equal(xa[k], xb[k]) for k in xa)


# ------------------------------------------------------------------------------ seed streams
def states(seed, purpose, start, stop):
    return {tuple(s.generate_state(4).tolist()) for s in episode_seeds(seed, purpose, start, stop)}


def test_evaluation_streams_never_coincide_with_collect_streams():
    collect_states, evaluate_states, controller_states = set(), set(), set()
    for s in range(25):
        collect_states |= states(s, "collect", 0, 300)
        evaluate_states |= states(s, "evaluate", 0, 300)
        controller_states |= states(s, "controller", 0, 20)
    assert len(collect_states) == len(evaluate_states) == 25 * 300  # no repeats inside a stream
    assert not collect_states & evaluate_states
    assert not controller_states & (collect_states | evaluate_states)
    # far episode indices of one stream do not run into another stream either
    assert not states(0, "evaluate", 10**6, 10**6 + 50) & states(0, "collect", 10**6, 10**6 + 50)
    # and the generators they seed differ from their first draw on
    ev = np.random.default_rng(episode_seeds(0, "evaluate", 0, 1)[0]).random(4)
    co = np.random.default_rng(episode_seeds(0, "collect", 0, 1)[0]).random(4)
    assert not np.array_equal(ev, co)


def test_seed_streams_are_stable_and_validated():
    a = episode_seeds(3, "collect", 5, 8)
    b = episode_seeds(3, "collect", 0, 8)[5:]
    assert [x.generate_state(4).tolist() for x in a] == [x.generate_state(4).tolist() for x in b]
    assert set(PURPOSES) >= {"collect", "evaluate"}
    for bad in (-1, 1.5, "0"):
        with pytest.raises(ValueError):
            episode_seeds(bad, "collect", 0, 1)
    with pytest.raises(ValueError):
        episode_seeds(0, "training", 0, 1)


# Regression test (was a bug in seeding.py): SeedSequence([seed, purpose]) flattens a seed >= 2**32 into two
# 32-bit words, so [s + 2**32, 0] ("collect") and [s, 1] ("evaluate") give the same entropy
# words [s, 1, 0, 0]: episode_seeds(s + 2**32, "collect", ...) == episode_seeds(s, "evaluate",
# ...), episode for episode. The streams "can never coincide" only for seeds < 2**32 (which
# episode_seeds does not enforce). E.g. put the purpose first, or reject seeds >= 2**32.
def test_large_seeds_do_not_collide_across_purposes():
    assert not states(5 + 2**32, "collect", 0, 3) & states(5, "evaluate", 0, 3)
    assert not states(7 + 2 * 2**32, "collect", 0, 3) & states(7, "controller", 0, 3)
