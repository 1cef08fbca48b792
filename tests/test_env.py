"""Tests for the Gymnasium view of the simulator (`KnobEnv`) and its agreement with `BatchSim`."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.seeding import np_random as gym_np_random

import haptic_click.sim  # noqa: F401  (registers the Gymnasium ids)
from haptic_click.sim.batch import TRUTH_STEP_KEYS, BatchSim
from haptic_click.sim.env import KnobEnv
from haptic_click.sim.knobs import KNOBS
from haptic_click.sim.physics import FAILURES

IDS = {"stirrer": "haptic_click/Stirrer-v0", "speaker": "haptic_click/Speaker-v0", "fan": "haptic_click/Fan-v0"}
KNOB_NAMES = sorted(KNOBS)
INFO_KEYS = {"success", "failure", "t", "click_step", *TRUTH_STEP_KEYS}


def plan(hold: int, rotate: int, n: int = 200) -> list[int]:
    """The nominal plan as an action list: hold, rotate for `rotate` steps, then stop."""
    return [0] * hold + [1] * rotate + [2] * (n - hold - rotate)


def rotate_steps(knob: str, deg: float) -> int:
    """Control steps of rotation that turn the wrist by about `deg` degrees."""
    return max(1, int(round(deg / KNOBS[knob].rotation_speed_dps / 0.05)))


def success_deg(knob: str) -> float:
    """A wrist rotation (degrees) in the middle of the knob's nominal success window."""
    return float(np.mean(KNOBS[knob].success_window_deg()))


def run_env(env, seed, actions):
    """Reset with `seed` and step `actions` until the episode ends; record everything."""
    obs, info = env.reset(seed=seed)
    rec = {"obs": [obs], "reward": [], "terminated": [], "truncated": [], "info": [info]}
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        for k, v in zip(("obs", "reward", "terminated", "truncated", "info"), (obs, r, term, trunc, info)):
            rec[k].append(v)
        if term or trunc:
            break
    return rec


def assert_same_rollout(a, b):
    assert len(a["obs"]) == len(b["obs"])
    for x, y in zip(a["obs"], b["obs"]):
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes()
    assert a["reward"] == b["reward"]
    assert a["terminated"] == b["terminated"] and a["truncated"] == b["truncated"]
    assert a["info"] == b["info"]


# ------------------------------------------------------------------ env checker and registry
@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_check_env_registered_warnings_are_errors(knob):
    env = gymnasium.make(IDS[knob])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_check_env_plain_instance_warnings_are_errors(knob):
    # a KnobEnv built by hand has no spec: the checker could only warn that it cannot
    # re-make it in other render modes, so that one check is skipped
    env = KnobEnv(knob)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_make_registered_ids(knob):
    env = gymnasium.make(IDS[knob])
    raw = env.unwrapped
    assert type(raw) is KnobEnv
    assert raw.spec.id == IDS[knob]
    assert raw.spec.kwargs["knob"] == knob  # the registry passes the knob as a kwarg
    assert raw.spec.namespace == "haptic_click" and raw.spec.name == knob.capitalize()
    assert raw.spec.version == 0
    assert env.observation_space == gymnasium.spaces.Box(-1.0, 1.0, (44,), np.float32)
    assert env.action_space == gymnasium.spaces.Discrete(3)
    env.close()


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_full_episode_through_make_has_no_warnings(knob):
    # gymnasium.make wraps the env in the passive checker and the order enforcer
    env = gymnasium.make(IDS[knob])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = run_env(env, 3, plan(5, rotate_steps(knob, KNOBS[knob].wall_deg * 0.8)))
    assert rec["terminated"][-1] or rec["truncated"][-1]
    for o in rec["obs"]:
        assert env.observation_space.contains(o)
    env.close()


# ------------------------------------------------------------------------------ seeding
@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_same_seed_is_bit_identical(knob):
    actions = plan(6, rotate_steps(knob, 0.7 * KNOBS[knob].wall_deg))
    a = run_env(KnobEnv(knob), 11, actions)
    b = run_env(KnobEnv(knob), 11, actions)
    assert_same_rollout(a, b)
    # and again on the same, already used instance
    env = KnobEnv(knob)
    run_env(env, 5, actions)
    assert_same_rollout(run_env(env, 11, actions), a)


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_different_seeds_differ(knob):
    actions = plan(6, rotate_steps(knob, 0.7 * KNOBS[knob].wall_deg))
    a = run_env(KnobEnv(knob), 11, actions)
    b = run_env(KnobEnv(knob), 12, actions)
    assert a["obs"][0].tobytes() != b["obs"][0].tobytes()
    n = min(len(a["obs"]), len(b["obs"]))
    assert all(a["obs"][t].tobytes() != b["obs"][t].tobytes() for t in range(n))
    assert [i["knob_angle"] for i in a["info"][1:n]] != [i["knob_angle"] for i in b["info"][1:n]]


def test_unseeded_resets_give_new_episodes():
    env = KnobEnv("stirrer")
    o1, _ = env.reset(seed=4)
    o2, _ = env.reset()
    assert o1.tobytes() != o2.tobytes()


def test_constructor_seed_is_used_by_the_first_reset():
    o1, _ = KnobEnv("fan", seed=9).reset()
    o2, _ = KnobEnv("fan").reset(seed=9)
    assert o1.tobytes() == o2.tobytes()


def test_gymnasium_np_random_is_default_rng():
    # the premise of the batch/env agreement: reset(seed=s) seeds np_random == default_rng(s)
    for s in (0, 1, 12345):
        g, _ = gym_np_random(s)
        assert g.bit_generator.state == np.random.default_rng(s).bit_generator.state


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_batch_equals_env_per_seed(knob):
    seeds = [0, 1, 7, 42, 1234]
    spec = KNOBS[knob]
    # a different plan per episode, so the batch holds episodes that end at different steps
    degs = [0.3, 0.75, 1.0, 1.2, 2.0]
    plans = [plan(4 + i, rotate_steps(knob, d * spec.wall_deg)) for i, d in enumerate(degs)]
    sim = BatchSim(knob, seeds)
    obs0 = sim.reset()
    b_obs, b_rew, b_term, b_trunc, b_truth, b_fail, b_succ = [obs0], [], [], [], [sim.truth], [], []
    t = 0
    while not sim.done.all():
        o, r, te, tr = sim.step(np.array([p[t] for p in plans]))
        b_obs.append(o), b_rew.append(r), b_term.append(te), b_trunc.append(tr)
        b_truth.append(sim.truth), b_fail.append(sim.failure), b_succ.append(sim.success.copy())
        t += 1
    for i, s in enumerate(seeds):
        rec = run_env(KnobEnv(knob), s, plans[i])
        n = len(rec["reward"])
        assert n >= 1
        assert b_term[n - 1][i] or b_trunc[n - 1][i]
        assert not any(b_term[k][i] or b_trunc[k][i] for k in range(n - 1))
        for k in range(n + 1):
            assert rec["obs"][k].tobytes() == b_obs[k][i].tobytes(), (s, k)
            for key in TRUTH_STEP_KEYS:
                assert rec["info"][k][key] == b_truth[k][key][i].item(), (s, k, key)
        for k in range(n):
            assert rec["reward"][k] == float(b_rew[k][i])
            assert rec["terminated"][k] == bool(b_term[k][i])
            assert rec["truncated"][k] == bool(b_trunc[k][i])
        assert rec["info"][-1]["failure"] == b_fail[n - 1][i]
        assert rec["info"][-1]["success"] == bool(b_succ[n - 1][i])
        assert rec["info"][-1]["click_step"] == int(sim.click_step[i])


def test_batch_of_one_equals_bigger_batch():
    seeds = [3, 5, 8]
    actions = np.array(plan(5, 14))
    big, small = BatchSim("speaker", seeds), BatchSim("speaker", [5])
    ob, os_ = big.reset(), small.reset()
    assert ob[1].tobytes() == os_[0].tobytes()
    for a in actions[:30]:
        ob, rb, _, _ = big.step(np.full(3, a))
        os_, rs, _, _ = small.step(np.array([a]))
        assert ob[1].tobytes() == os_[0].tobytes() and rb[1] == rs[0]
        assert big.raw[1].tobytes() == small.raw[0].tobytes()


# ------------------------------------------------------------------------------ actions
@pytest.mark.parametrize("bad", [3, -1, 1.5, "a", None, 2.0, np.float64(1.5), np.int64(7), [1]])
def test_invalid_actions_raise_value_error(bad):
    env = KnobEnv("stirrer")
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(bad)
    # the refused action did not advance the episode
    assert env.sim.t == 0
    env.step(0)
    assert env.sim.t == 1


# Regression test (was a bug in env.py KnobEnv.step): a 0-d numpy array is converted with int() *before*
# it is validated, so np.array(1.5) is silently truncated to 1 (rotate) instead of raising
# ValueError; np.array([1]) raises TypeError from int() instead of ValueError.
@pytest.mark.parametrize("bad", [np.array(1.5), np.array([1])])
def test_invalid_ndarray_actions_raise_value_error(bad):
    env = KnobEnv("stirrer")
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(bad)


@pytest.mark.parametrize("good", [0, 1, 2, np.int64(1), np.int8(2), np.array(1)])
def test_valid_action_types(good):
    env = KnobEnv("stirrer")
    env.reset(seed=0)
    env.step(good)
    assert env.sim.phase[0] == int(good)


def test_plan_only_moves_forward():
    env = KnobEnv("stirrer")
    env.reset(seed=0)
    env.step(1)
    env.step(0)
    assert env.sim.phase[0] == 1
    env.step(2)
    env.step(1)
    assert env.sim.phase[0] == 2


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError):
        KnobEnv("fan").step(0)


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_step_after_termination_raises(knob):
    env = KnobEnv(knob)
    rec = run_env(env, 2, plan(5, rotate_steps(knob, 0.8 * KNOBS[knob].wall_deg)))
    assert rec["terminated"][-1]
    with pytest.raises(RuntimeError):
        env.step(2)
    with pytest.raises(RuntimeError):
        env.step(0)
    env.reset(seed=2)  # a reset starts over
    env.step(0)


def test_step_after_truncation_raises():
    env = KnobEnv("stirrer", max_steps=7)
    rec = run_env(env, 0, [0] * 20)  # never rotates: truncated
    assert len(rec["reward"]) == 7
    assert rec["truncated"][-1] and not rec["terminated"][-1]
    assert rec["info"][-1]["failure"] == "timeout" and not rec["info"][-1]["success"]
    with pytest.raises(RuntimeError):
        env.step(0)


# --------------------------------------------------------------------------------- info
@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_info_carries_success_failure_and_truth(knob):
    spec = KNOBS[knob]
    outcomes = set()
    for seed, deg in [
        (0, 0.2 * spec.wall_deg),
        (1, success_deg(knob)),
        (2, 1.6 * spec.wall_deg),
        (3, success_deg(knob)),
    ]:
        rec = run_env(KnobEnv(knob), seed, plan(5, rotate_steps(knob, deg)))
        for k, info in enumerate(rec["info"]):
            assert set(info) >= INFO_KEYS
            assert isinstance(info["success"], bool)
            assert info["failure"] is None or info["failure"] in FAILURES
            assert info["t"] == k
            for key in ("knob_angle", "gripper_angle", "contact_torque"):
                assert isinstance(info[key], float) and np.isfinite(info[key])
            for key in ("click", "slip", "wall"):
                assert isinstance(info[key], bool)
            assert isinstance(info["click_step"], int)
        end = rec["info"][-1]
        assert end["success"] != (end["failure"] is not None)  # exactly one verdict at the end
        assert rec["reward"][-1] == (1.0 if end["success"] else -1.0)
        clicks = [k for k, i in enumerate(rec["info"]) if i["click"]]
        assert clicks == ([end["click_step"]] if end["click_step"] >= 0 else [])
        assert all(r in (-1.0, 0.0, 1.0) and isinstance(r, float) for r in rec["reward"])
        outcomes.add(end["failure"])
    assert None in outcomes and len(outcomes) >= 2  # the plans above reach both verdicts


def test_reset_info_is_at_rest():
    _, info = KnobEnv("speaker").reset(seed=3)
    assert info["t"] == 0 and info["click_step"] == -1
    assert not info["success"] and info["failure"] is None
    assert info["knob_angle"] == 0.0 and info["gripper_angle"] == 0.0
    assert not (info["click"] or info["slip"] or info["wall"])
