"""Touch must matter: a blind timer fails, the click oracle wins, chance stays near the paper's.

Loose bounds on a few episodes (the datasheet's calibration on 400 episodes per
knob comes from `bench/calibrate_sim.py`); plus the oracle's and the timer's
own contracts.
"""

from __future__ import annotations

import numpy as np
import pytest

import haptic_click as hc
from haptic_click.control.policy import fit_timer
from haptic_click.sim import BatchSim, ClickOracle, NominalPlan, calibration_table, timer_sweep
from haptic_click.sim.calibration import outcomes
from haptic_click.sim.seeding import episode_seeds

KNOB_NAMES = hc.sim.KNOB_NAMES


@pytest.mark.slow
@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_a_blind_timer_fails_and_the_oracle_wins(knob):
    c = calibration_table(knob, n_episodes=80, seed=3, holds=(5,), rotates=range(4, 81, 2))
    assert c["timer"]["rate"] <= 0.65, c["timer"]  # target <= 50 % on 400 episodes
    assert c["oracle"]["rate"] >= 0.95, c["oracle"]  # target >= 98 %
    assert 0.12 <= c["chance"]["rate"] <= 0.55, c["chance"]  # target 25-40 %
    assert c["oracle"]["rate"] > c["timer"]["rate"] + 0.3


def test_the_click_moves_in_wrist_time():
    """The per-episode rest position and wrist speed spread the click over many control steps."""
    out = outcomes(BatchSim("stirrer", episode_seeds(0, "evaluate", 0, 60)), ClickOracle(1))
    click = out["click_step"]
    assert (click > 0).all()
    assert np.ptp(click) >= 15  # the success window is ~7-10 steps wide


def test_timer_sweep_shape_and_hold_independence():
    seeds = episode_seeds(0, "evaluate", 0, 12)
    rates = timer_sweep("speaker", seeds, holds=(5, 9), rotates=(10, 20, 30))
    assert rates.shape == (2, 3) and np.all((rates >= 0) & (rates <= 1))
    # the knob does not move while the gripper holds: the hold changes nothing mechanical
    np.testing.assert_array_equal(rates[0], rates[1])


def test_click_oracle_contract():
    oracle = ClickOracle(2, hold=3)
    oracle.reset(4)
    with pytest.raises(RuntimeError, match="attach"):
        oracle.act(np.zeros((4, 44)))
    with pytest.raises(ValueError, match="4 episodes"):
        oracle.attach(BatchSim("fan", episode_seeds(0, "evaluate", 0, 3)))
    with pytest.raises(ValueError):
        ClickOracle(-1)
    sim = BatchSim("stirrer", episode_seeds(0, "evaluate", 0, 4))
    out = hc.sim.rollout(sim, oracle)
    # it stops exactly k steps after the click: a_{c+k+1} is the first stop
    assert np.array_equal(out["stop_step"], out["click_step"] + 3)
    assert (out["actions"][:, 1:4] == 0).all() and (out["actions"][:, 4] == 1).all()


def test_fit_timer_reads_only_plans_and_outcomes():
    rng = np.random.default_rng(0)
    n, t = 40, 30
    rotate = rng.integers(3, 15, n)
    actions = np.zeros((n, t), np.int64)
    for i, r in enumerate(rotate):
        actions[i, 5 : 5 + r] = 1
        actions[i, 5 + r :] = 2
    success = np.abs(rotate - 9) <= 1
    data = hc.HapticDataset(
        obs=rng.uniform(-1, 1, (n, t, 44)).astype(np.float32),
        actions=actions,
        rewards=np.zeros((n, t), np.int8),
        lengths=np.full(n, t),
        success=success,
    )
    plan = fit_timer(data, smooth=0)
    assert isinstance(plan, NominalPlan) and plan.name == "timer"
    assert int(plan.hold) == 4 and int(plan.rotate) in (8, 9, 10)
    assert int(fit_timer(data, smooth=1).rotate) == 9


def test_fit_timer_on_the_standard_data_is_still_blind():
    data = hc.load_standard(knob="stirrer")
    r = hc.evaluate.closed_loop(fit_timer(data), "stirrer", n_episodes=100, seed=5)
    assert 0.15 <= r["rate"] <= 0.65


def test_episode_truth_records_the_variation():
    ds = hc.collect("speaker", 3, 3, seed=4, progress=False)
    for key, lo, hi in (("free_travel_deg", 0.0, 40.0), ("speed_dps", 30.0, 50.0), ("k_s", 0.5, 5.0)):
        v = ds.truth[key]
        assert v.shape == (6,) and v.dtype == np.float32 and np.all((v >= lo) & (v <= hi)), (key, v)


def test_datasheet_calibration_table():
    from haptic_click.data.datasheet import calibration_lines

    c = {"fan": calibration_table("fan", n_episodes=6, seed=1, holds=(5,), rotates=(20, 40))}
    c["fan"]["threshold"] = {"rate": 0.5, "ci95": [0.2, 0.8], "episodes": 6, "failures": {"stuck": 3}}
    md = "\n".join(calibration_lines(c))
    assert "| fan |" in md and "(hold 5, rotate " in md and "threshold" in md and "fan, threshold: stuck 3" in md
