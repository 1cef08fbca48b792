"""Every failure mode (and success) is reachable, and the expert labels agree with the outcomes.

Reachability is shown with scripted plans (hold, rotate for r steps, stop) over a grid of
episode seeds and rotation amounts, run as one batch; each found reason is then reproduced
as a plain action sequence through `KnobEnv` and through `collect.rollout`.
"""

import numpy as np
import pytest

from haptic_click.sim.controller import NominalPlan
from haptic_click.sim.batch import BatchSim
from haptic_click.sim.episodes import rollout
from haptic_click.sim.controller import ChanceController
from haptic_click.sim.env import KnobEnv
from haptic_click.sim.knobs import KNOBS
from haptic_click.sim.seeding import episode_seeds

SWITCH_FAILURES = ["insufficient_rotation", "excessive_rotation", "wall_push", "near_breaking", "slip"]
EXPECTED = {"stirrer": SWITCH_FAILURES, "speaker": SWITCH_FAILURES, "fan": SWITCH_FAILURES + ["second_click", "stuck"]}
CASES = [(k, r) for k in sorted(EXPECTED) for r in EXPECTED[k]]
IMMEDIATE = ("slip", "near_breaking")  # these end the episode at once
HOLD = 5
GRID_SEEDS = 20


Plan = NominalPlan  # the scripted nominal plan (fixed hold and rotation per episode)


def actions_of(hold, rotate, n=200):
    return [0] * hold + [1] * rotate + [2] * (n - hold - rotate)


def run(knob, seeds, policy):
    """Step a BatchSim to the end, recording per step the failure code and the period's
    maximum knob travel, besides the rollout arrays ([B, T], row 0 = reset)."""
    sim = BatchSim(knob, seeds)
    obs = sim.reset()
    policy.reset(sim.n)
    th_max = [sim.dyn.th.copy()]
    keys = ("knob_angle", "click", "slip", "wall")
    rec = {
        "reward": [np.zeros(sim.n, np.int8)],
        "action": [np.zeros(sim.n, np.int64)],
        "code": [sim.code.copy()],
        **{k: [sim.truth[k]] for k in keys},
    }
    lengths = np.ones(sim.n, dtype=np.int64)
    while not sim.done.all():
        live = ~sim.done
        obs, r, _, _ = sim.step(np.where(live, policy.act(obs), 0))
        th_max.append(sim.period["th_max"])
        lengths += live
        rec["reward"].append(r), rec["action"].append(np.where(live, sim.phase, 0))
        rec["code"].append(sim.code.copy())
        for k in keys:
            rec[k].append(sim.truth[k])
    out = {k: np.stack(v, axis=1) for k, v in rec.items()}
    out["th_max"] = np.stack(th_max, axis=1)
    out.update(
        sim=sim,
        lengths=lengths,
        failure=[f or "" for f in sim.failure],
        success=sim.success.copy(),
        click_step=sim.click_step.copy(),
        stop_step=sim.stop_step.copy(),
    )
    return out


_GRIDS = {}


def grid_of(knob):
    """Plans over GRID_SEEDS seeds x every rotation from 1 step to 1.5x the far wall (cached)."""
    if knob not in _GRIDS:
        spec = KNOBS[knob]
        r_max = int(np.ceil(1.5 * spec.wall_deg / spec.rotation_speed_dps / 0.05))
        seeds = np.repeat(np.arange(GRID_SEEDS), r_max)
        rotate = np.tile(np.arange(1, r_max + 1), GRID_SEEDS)
        out = run(knob, seeds.tolist(), Plan(HOLD, rotate))
        out.update(knob=knob, seeds=seeds, rotate=rotate)
        _GRIDS[knob] = out
    return _GRIDS[knob]


def final(out, key, b):
    return out[key][b, out["lengths"][b] - 1]


# ------------------------------------------------------------------------- reachability
@pytest.mark.parametrize("knob,reason", CASES)
def test_failure_reason_is_reachable_with_a_scripted_plan(knob, reason):
    g = grid_of(knob)
    sim, kp = g["sim"], g["sim"].kp
    hits = [b for b, f in enumerate(g["failure"]) if f == reason]
    assert hits, f"{knob}: no plan of the grid reaches {reason}"
    for b in hits:
        L = g["lengths"][b]
        ended_at_once = g["stop_step"][b] < 0 or L - 1 < g["stop_step"][b] + sim.settle_steps - 1
        assert final(g, "reward", b) == -1
        if reason == "insufficient_rotation":
            assert final(g, "action", b) == 2 and not g["wall"][b, :L].any()
            assert final(g, "knob_angle", b) < kp["click_angle"][b]
            if KNOBS[knob].mechanism == "switch":
                assert g["click_step"][b] == -1
        elif reason in ("excessive_rotation", "wall_push"):
            assert g["wall"][b, :L].any() and not ended_at_once
        elif reason == "near_breaking":
            assert final(g, "wall", b) and ended_at_once
        elif reason == "slip":
            assert final(g, "slip", b) and ended_at_once
        elif reason == "second_click":
            assert g["th_max"][b, :L].max() >= kp["window_hi"][b]
        elif reason == "stuck":
            assert g["click_step"][b] >= 0 and final(g, "action", b) == 2
            assert kp["click_angle"][b] <= final(g, "knob_angle", b) < kp["window_lo"][b]
    # the first hit, replayed as a plain action sequence through the env and through rollout
    b = hits[0]
    seed, rot = int(g["seeds"][b]), int(g["rotate"][b])
    env = KnobEnv(knob)
    env.reset(seed=seed)
    for a in actions_of(HOLD, rot):
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert info["failure"] == reason, (seed, rot)
    out = rollout(BatchSim(knob, [seed]), Plan(HOLD, rot))
    assert out["failure"][0] == reason and out["lengths"][0] == g["lengths"][b]


@pytest.mark.parametrize("knob", sorted(KNOBS))
def test_success_is_reachable(knob):
    g = grid_of(knob)
    kp = g["sim"].kp
    hits = np.flatnonzero(g["success"])
    assert len(hits)
    for b in hits:
        th = final(g, "knob_angle", b)
        assert g["failure"][b] == "" and g["click_step"][b] >= 0
        assert kp["window_lo"][b] - 1e-6 <= th <= kp["window_hi"][b]
        assert not final(g, "wall", b) and final(g, "action", b) == 2
    env = KnobEnv(knob)
    env.reset(seed=int(g["seeds"][hits[0]]))
    for a in actions_of(HOLD, int(g["rotate"][hits[0]])):
        _, r, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert info["success"] and info["failure"] is None and r == 1.0


def test_timeout_is_reachable():
    env = KnobEnv("speaker", max_steps=12)
    env.reset(seed=0)
    for _ in range(12):
        _, r, term, trunc, info = env.step(0)
    assert trunc and not term and info["failure"] == "timeout" and r == 0.0


@pytest.mark.parametrize("knob", sorted(KNOBS))
def test_chance_controller_reaches_success_and_failures(knob):
    # the collection controller itself over a few hundred seeds: the common outcomes
    # appear and the success rate is near the paper's (25-40 %)
    n = 400
    sim = BatchSim(knob, episode_seeds(0, "collect", 0, n))
    out = rollout(sim, ChanceController(knob, episode_seeds(0, "controller", 0, 1)[0]))
    reasons = set(out["failure"].tolist())
    assert {"", "insufficient_rotation", "near_breaking", "slip"} <= reasons
    if knob == "fan":
        assert "second_click" in reasons
    assert 0.2 <= out["success"].mean() <= 0.45
    last = out["rewards"][np.arange(n), out["lengths"] - 1]
    assert np.array_equal(last, np.where(out["success"], 1, -1))  # labels agree with verdicts


# ------------------------------------------------------------------------------ labels
@pytest.mark.parametrize("knob", sorted(KNOBS))
def test_positive_labels_only_after_the_click(knob):
    g = grid_of(knob)
    for b in range(len(g["success"])):
        pos = np.flatnonzero(g["reward"][b, : g["lengths"][b]] == 1)
        if len(pos):
            assert g["click_step"][b] >= 0 and pos[0] >= g["click_step"][b]
            assert np.all(g["action"][b, pos] == 2)  # +1 marks stopped frames
            assert np.all(g["code"][b, pos] == 0)


@pytest.mark.parametrize("knob", sorted(KNOBS))
def test_negative_labels_from_the_failure_on(knob):
    g = grid_of(knob)
    for b in range(len(g["success"])):
        L = g["lengths"][b]
        r, code, act = g["reward"][b, :L], g["code"][b, :L], g["action"][b, :L]
        assert set(np.unique(r).tolist()) <= {-1, 0, 1}
        failed = np.flatnonzero(code > 0)
        if len(failed):
            assert np.all(r[failed[0] :] == -1)  # once failed, always -1
        # -1 before a failure only at stopped frames (stopped outside the window)
        early = (r == -1) & (code == 0)
        assert np.all(act[early] == 2)
        assert np.all(r[act < 2][code[act < 2] == 0] == 0)  # holding/rotating cleanly: 0
        if g["success"][b]:
            assert r[-1] == 1
        else:
            assert r[-1] == -1
            if g["failure"][b] in ("insufficient_rotation", "stuck"):
                # stopped outside the window: -1 once the knob no longer advances
                assert r[act == 2][-1] == -1


@pytest.mark.parametrize("knob", sorted(KNOBS))
def test_successful_episodes_end_with_positive_frames(knob):
    g = grid_of(knob)
    settle = g["sim"].settle_steps
    for b in np.flatnonzero(g["success"]):
        r = g["reward"][b, : g["lengths"][b]]
        first = np.flatnonzero(r == 1)[0]
        assert np.all(r[first:] == 1)  # a block of +1 up to the end
        # a knob that stops in the fan's dead zone can still be pulled into the well while it
        # settles, so the block may be short, but it always holds the verdict frame
        assert len(r) - first >= 1 and first > g["stop_step"][b] - 1 - settle


# Regression test (batch.py labels): a stopped frame is labelled -1 only once the knob no
# longer advances toward the window; while the stored twist still carries it on (the click
# completing just after the stop command, e.g. KnobEnv("stirrer").reset(seed=8) with
# [0]*5 + [1]*16 + [2]*...) the label is 0. Rarely a knob stalls, then is pulled into the well.
@pytest.mark.parametrize("knob", sorted(KNOBS))
def test_successful_episodes_have_negative_labels_only_while_stopped_short(knob):
    # A success can hold a -1 frame only where the knob was stopped outside the window and
    # not advancing (it was then pulled in while settling); it never follows a +1 frame.
    g = grid_of(knob)
    for b in np.flatnonzero(g["success"]):
        L = g["lengths"][b]
        r, act = g["reward"][b, :L], g["action"][b, :L]
        neg = np.flatnonzero(r == -1)
        assert np.all(act[neg] == 2)
        if len(neg):
            assert neg.max() < np.flatnonzero(r == 1)[0]
    rate = np.mean([(g["reward"][b] == -1).any() for b in np.flatnonzero(g["success"])])
    assert rate < 0.02
