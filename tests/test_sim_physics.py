"""Property tests of the simulator's physics, sensor chain, fingertip, controller and episodes."""

from unittest import mock

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from haptic_click.sim.controller import NominalPlan
from haptic_click.sim import physics
from haptic_click.sim.batch import TRUTH_STEP_KEYS, BatchSim
from haptic_click.sim.episodes import rollout
from haptic_click.sim.controller import ChanceController
from haptic_click.sim.detent import stack_params, switch_windows, wells_windows
from haptic_click.sim.fingertip import LAYOUT, N_CELLS, N_TAXELS, FingertipLayout, contact_forces, load_layout
from haptic_click.sim.knobs import DEG, KNOBS, switch_torque, wells_torque
from haptic_click.sim.physics import FAILURES, GRID_DEG, KnobDynamics, _GRID, detent_table, draw_knob_params
from haptic_click.sim.sensor import COUNTS_MAX
from haptic_click.sim.tactile import Tactile, draw_grasp_params

KNOB_NAMES = sorted(KNOBS)
knobs = st.sampled_from(KNOB_NAMES)
seeds = st.integers(0, 2**31 - 1)
SETTINGS = settings(max_examples=30, deadline=None)


Plan = NominalPlan  # the scripted nominal plan (fixed hold and rotation per episode)


def rotate_steps(knob, frac):
    """Control steps of rotation that turn the wrist through `frac` of the far wall's travel."""
    spec = KNOBS[knob]
    return max(1, int(round(frac * spec.wall_deg / spec.rotation_speed_dps / 0.05)))


def run_recorded(knob, episode_seeds, hold, rotate):
    """Step a BatchSim under a Plan, recording per step the physics summary and the state."""
    sim = BatchSim(knob, episode_seeds)
    policy = Plan(hold, rotate)
    obs = sim.reset()
    policy.reset(sim.n)
    periods = []
    rec = {
        "obs": [obs],
        "raw": [sim.raw.copy()],
        "truth": [sim.truth],
        "reward": [],
        "code": [sim.code.copy()],
        "live": [],
        "term": [],
        "trunc": [],
    }
    while not sim.done.all():
        rec["live"].append(~sim.done)
        obs, r, te, tr = sim.step(policy.act(obs))
        periods.append(sim.period)
        for k, v in (
            ("obs", obs),
            ("raw", sim.raw.copy()),
            ("truth", sim.truth),
            ("reward", r),
            ("code", sim.code.copy()),
            ("term", te),
            ("trunc", tr),
        ):
            rec[k].append(v)
    rec["periods"] = periods
    return sim, rec


# ------------------------------------------------------------------------ click vs travel
def peak_angle(spec, p, table):
    """Travel of the detent torque's maximum before the click angle (rad)."""
    before = _GRID <= p["click_angle"]
    return _GRID[before][np.argmax(table[before])]


@SETTINGS
@given(knob=knobs, seed=seeds, hold=st.integers(1, 8), frac=st.floats(0.05, 1.6))
def test_no_click_without_crossing_the_detent_peak(knob, seed, hold, frac):
    ss = [seed, seed + 1, seed + 2]
    sim, rec = run_recorded(knob, ss, hold, rotate_steps(knob, frac))
    th_max = np.maximum.accumulate(np.stack([p["th_max"] for p in rec["periods"]]), axis=0)
    clicks = np.stack([t["click"] for t in rec["truth"]])  # [T+1, B]
    angle = np.stack([t["knob_angle"] for t in rec["truth"]]).astype(np.float64)
    live = np.stack(rec["live"])
    for b in range(sim.n):
        p = {k: v[b] for k, v in sim.kp.items()}
        peak = peak_angle(sim.spec, p, sim.dyn.table[b])
        assert peak < p["click_angle"]
        assert sim.dyn.detent(np.full(sim.n, p["click_angle"]))[b] < sim.dyn.table[b].max()
        steps = np.flatnonzero(clicks[:, b])
        assert len(steps) <= 1  # one click event at most
        assert not clicks[0, b]
        crossed = (th_max[:, b] >= p["click_angle"]) & live[:, b]
        if len(steps):
            t = steps[0]
            assert t == sim.click_step[b]
            assert th_max[t - 1, b] >= peak  # the knob travelled past the peak
            assert t - 1 == np.flatnonzero(crossed)[0]  # in the very step it crossed
            event("clicked")
        else:
            assert sim.click_step[b] == -1
            assert not crossed.any()
            # end-of-step angles of a running episode stayed before the click angle
            assert np.all(angle[1:, b][live[:, b]] < p["click_angle"])
            event("no click")


# ---------------------------------------------------------------- friction limit of the grasp
@SETTINGS
@given(knob=knobs, seed=seeds, rotate_ms=st.integers(0, 3500), speed=st.floats(0.5, 3.0))
def test_sticking_contact_torque_never_exceeds_static_limit(knob, seed, rotate_ms, speed):
    spec = KNOBS[knob]
    params = [draw_knob_params(spec, np.random.default_rng(seed + i)) for i in range(4)]
    for q in params:
        q["speed"] *= speed
    dyn = KnobDynamics(spec, params)
    limit, kinetic = dyn.p["slip_limit"], dyn.p["slip_kinetic"]
    rows = np.ones(4, bool)
    slipped_any = False
    # one substep per call, to see every 1 kHz state
    with mock.patch.object(physics, "SUBSTEPS", 1):
        for k in range(rotate_ms + 300):
            delta = dyn.delta.copy()
            dyn.advance(np.full(4, k < rotate_ms), rows)
            stick = ~dyn.slipping
            assert np.all(np.abs(dyn.tc[stick]) <= limit[stick] * (1 + 1e-12))
            assert np.allclose(np.abs(dyn.tc[~stick]), kinetic[~stick], rtol=1e-12)
            assert np.array_equal(dyn.delta[stick], delta[stick])  # no slip offset change
            slipped_any |= bool((~stick).any())
    event("slipped" if slipped_any else "stuck to the knob throughout")


def test_pushing_into_the_wall_does_slip_within_the_limits():
    # deterministic companion of the property above: make sure slipping is exercised
    spec = KNOBS["fan"]
    params = [draw_knob_params(spec, np.random.default_rng(s)) for s in range(8)]
    dyn = KnobDynamics(spec, params)
    slipped = np.zeros(8, bool)
    with mock.patch.object(physics, "SUBSTEPS", 1):
        for _ in range(4000):
            dyn.advance(np.ones(8, bool), np.ones(8, bool))
            slipped |= dyn.slipping
            assert np.all(np.abs(dyn.tc) <= dyn.p["slip_limit"] * (1 + 1e-12))
    assert slipped.sum() >= 4


# ---------------------------------------------------------------- sensor chain and normaliser
@SETTINGS
@given(knob=knobs, seed=seeds, hold=st.integers(1, 12), frac=st.floats(0.05, 1.6))
def test_raw_counts_are_integers_in_range_and_obs_normalised(knob, seed, hold, frac):
    sim, rec = run_recorded(knob, [seed, seed + 7], hold, rotate_steps(knob, frac))
    for raw, obs in zip(rec["raw"], rec["obs"]):
        assert raw.shape == (2, N_TAXELS) and obs.shape == (2, N_TAXELS)
        assert np.issubdtype(raw.dtype, np.integer)
        assert raw.min() >= 0 and raw.max() <= COUNTS_MAX
        assert obs.dtype == np.float32
        assert np.all(np.isfinite(obs)) and obs.min() >= -1.0 and obs.max() <= 1.0
    # the normalisation is the paper's: grasp offset subtracted, scale from the hold
    raw, obs = rec["raw"][-1], rec["obs"][-1]
    expect = np.clip((raw - sim.normalise.offset) / sim.normalise.scale, -1, 1).astype(np.float32)
    assert np.array_equal(obs, expect)


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_hold_frames_stay_within_005_after_normalisation(knob):
    sim = BatchSim(knob, list(range(16)), calib_steps=10)
    o0 = sim.reset()
    assert np.abs(o0).max() <= 0.05 + 1e-6


# ------------------------------------------------------------------------------ detent tables
@SETTINGS
@given(knob=knobs, seed=seeds)
def test_detent_tables(knob, seed):
    spec = KNOBS[knob]
    p = draw_knob_params(spec, np.random.default_rng(seed))
    table = detent_table(spec, p)
    assert table.shape == _GRID.shape and np.all(np.isfinite(table))
    slope = np.diff(table) / (GRID_DEG * DEG)
    # a snap-through somewhere: the torque falls faster than the softest coupling (1 N·m/rad)
    assert slope.min() < -1.0
    first = int(np.searchsorted(_GRID, p["click_angle"])) + 1  # grid up to the first click
    i_peak = int(np.argmax(table[:first]))
    assert abs(table[i_peak] - p["detent_peak"]) <= 0.05 * p["detent_peak"]
    assert np.argmin(slope[:first]) >= i_peak  # the steep drop comes right after the peak
    assert slope[:first].min() == pytest.approx(slope.min())  # and it is the steepest of all
    if spec.mechanism == "switch":
        start, end = p["click_start"], p["click_start"] + p["click_width"]
        assert np.all(table[_GRID <= start] == 0.0) and np.all(table[_GRID >= end] == 0.0)
        assert table.min() == pytest.approx(-0.5 * p["detent_peak"], rel=0.05)
        # asymmetric: rises over most of the click, drops fast
        rise = _GRID[i_peak] - start
        assert rise > 0.45 * p["click_width"]
    else:
        sp, cap, free = p["spacing"], p["capture"], p["free_travel"]
        assert np.all(table[_GRID < free] == 0.0)  # nothing in the OFF dwell before the first well
        for k in range(spec.n_wells):

            def at(u):
                return float(wells_torque(u, sp, cap, p["detent_peak"], p["snap"], spec.n_wells))

            assert at(k * sp) == 0.0  # a well is an equilibrium
            assert at(k * sp + 0.5 * cap) > 0.0  # pushes back on the forward side
            if k > 0:
                assert at(k * sp - 0.5 * cap) < 0.0  # pulls forward into the well
        between = (_GRID > free + cap + 1e-9) & (_GRID < free + sp - cap - 1e-9)
        assert np.all(table[between] == 0.0)  # stuck in between: no torque


@pytest.mark.parametrize("knob", [k for k in KNOB_NAMES if KNOBS[k].mechanism == "switch"])
def test_compiled_switch_windows_are_the_numpy_function_to_2_ulp(knob):
    """`detent.switch_windows` (the tables' compiled pass) against `knobs.switch_torque` on 300 episodes:
    to 2 ulp, as numpy's vectorised ``x ** 1.5`` rounds otherwise than libm's power in the last bit
    on some CPUs (the simulator runs the compiled pass only); zero at exactly the same points."""
    spec, rng = KNOBS[knob], np.random.default_rng(3)
    p = stack_params([draw_knob_params(spec, rng) for _ in range(300)])
    keys = ("click_start", "click_width", "peak_fraction", "detent_peak", "snap")
    q = {k: p[k][:, None] for k in keys}
    lo, hi = q["click_start"] - 0.01, q["click_start"] + q["click_width"] + q["snap"] + 0.01
    u = lo + (hi - lo) * rng.random((300, 400))
    u_peak = q["click_start"] + q["peak_fraction"] * q["click_width"]
    u[:, :4] = np.concatenate([q["click_start"], u_peak, u_peak + q["snap"], q["click_start"] + q["click_width"]], 1)
    got = np.empty(u.shape)
    switch_windows(u.ravel(), 400 * np.arange(300), *(p[k] for k in keys), got)  # on the branches' edges too
    want = switch_torque(u, *(q[k] for k in keys))
    np.testing.assert_array_max_ulp(got, want, maxulp=2)
    assert np.array_equal(got == 0, want == 0) and np.array_equal(np.signbit(got), np.signbit(want))


def test_compiled_wells_windows_are_the_numpy_function_bit_for_bit():
    """`detent.wells_windows` (the tables' compiled pass) against `knobs.wells_torque` on 300 episodes."""
    spec, rng = KNOBS["fan"], np.random.default_rng(3)
    p = stack_params([draw_knob_params(spec, rng) for _ in range(300)])
    u = rng.uniform(-0.5, 3.0, (300, 400))
    u[:, :5] = np.outer(p["spacing"], [0.0, 0.5, 1.0, 1.5, 2.0]) + p["free_travel"][:, None]  # on the ties of round()
    keys = ("free_travel", "spacing", "capture", "detent_peak", "snap")
    got = np.empty(u.shape)
    wells_windows(u.ravel(), 400 * np.arange(300), *(p[k] for k in keys), float(spec.n_wells), got)
    q = {k: p[k][:, None] for k in keys}
    want = wells_torque(u - q["free_travel"], q["spacing"], q["capture"], q["detent_peak"], q["snap"], spec.n_wells)
    np.testing.assert_array_equal(got, want)
    assert (want > 0).any() and (want < 0).any()


# Regression test (was a bug in physics.draw_knob_params): the design asks for a snap-through, i.e. the detent
# torque falling faster than the finger coupling (dτ/dθ < -k_s). The snap width is drawn as
# 0.3-0.8 deg (switch) / 0.5-1.5 deg (wells) independently of the peak torque and of k_s
# (1-5 N·m/rad), so in many episodes the steepest slope is shallower than that episode's k_s:
# the click is then quasi-static (knob speed only ~2x the wrist's at the click instead of ~8x).
# Measured over 2000 seeds: speaker 35 %, fan 6.7 %, stirrer 3.6 % of the episodes.
@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_snap_through_is_steeper_than_the_episode_coupling(knob):
    spec = KNOBS[knob]
    bad = []
    for s in range(500):
        p = draw_knob_params(spec, np.random.default_rng(s))
        slope = np.diff(detent_table(spec, p)) / (GRID_DEG * DEG)
        if not slope.min() < -p["k_s"]:
            bad.append((s, round(float(slope.min()), 2), round(float(p["k_s"]), 2)))
    assert not bad, f"{len(bad)}/500 episodes without snap-through, e.g. {bad[:3]}"


def test_detent_functions_broadcast():
    u = np.linspace(-0.2, 2.0, 12).reshape(3, 4)
    assert switch_torque(u, 0.1, 0.5, 0.8, 0.04, 0.01).shape == (3, 4)
    assert wells_torque(u, 0.785, 0.35, 0.1, 0.02, 3).shape == (3, 4)
    peaks = np.array([0.02, 0.04])[:, None]
    assert switch_torque(np.linspace(0, 1, 5)[None], 0.1, 0.5, 0.8, peaks, 0.01).shape == (2, 5)


# --------------------------------------------------------------------------------- fingertip
def test_fingertip_layout():
    lay = load_layout()
    assert len(lay.region) == N_CELLS == 22 and N_TAXELS == 44
    assert lay.center.shape == (22, 3) and lay.normal.shape == (22, 3) and lay.size.shape == (22, 2)
    regions = list(lay.region)
    assert regions.count("pad") == 15 and len(lay.pad) == 15
    assert sum(r.startswith("side") for r in regions) == 2
    assert sum(r.startswith("tip") for r in regions) == 4
    assert regions.count("back") == 1
    pad = lay.pad
    assert np.all(lay.counts_per_n[pad] == 1600)
    assert sorted(set(np.round(lay.center[pad, 0], 6))) == [2.5, 8.5, 14.5, 20.5, 26.5]
    assert sorted(set(np.round(lay.center[pad, 2], 6) + 0.0)) == [-5.6, 0.0, 5.6]
    sides = [i for i, r in enumerate(regions) if r.startswith("side")]
    assert np.all(lay.counts_per_n[sides] == 400)
    others = [i for i, r in enumerate(regions) if r.startswith("tip") or r == "back"]
    assert np.all(lay.counts_per_n[others] == 600)
    # pad cells saturate near 30 psi: about 7 N
    assert np.allclose(lay.saturation_force()[pad], 7.0, rtol=0.02)
    assert np.all(np.linalg.norm(lay.normal, axis=1) > 0.99)


def test_mirrored_finger_flips_y_and_z():
    m = LAYOUT.mirrored()
    assert isinstance(m, FingertipLayout)
    assert m.region == LAYOUT.region
    assert np.array_equal(m.center[:, 0], LAYOUT.center[:, 0])
    assert np.array_equal(m.center[:, 1:], -LAYOUT.center[:, 1:])
    assert np.array_equal(m.normal[:, 0], LAYOUT.normal[:, 0])
    assert np.array_equal(m.normal[:, 1:], -LAYOUT.normal[:, 1:])
    assert np.array_equal(m.size, LAYOUT.size)
    assert np.array_equal(m.counts_per_n, LAYOUT.counts_per_n)
    assert len(m.pad) == 15 and np.array_equal(m.pad, LAYOUT.pad)
    mm = m.mirrored()
    assert np.array_equal(mm.center, LAYOUT.center) and np.array_equal(mm.normal, LAYOUT.normal)
    # the fingers face each other: the pads' normals point opposite ways
    assert np.allclose(m.normal[LAYOUT.pad], -LAYOUT.normal[LAYOUT.pad])


# ------------------------------------------------------------------------- contact forces
_PAD = LAYOUT.pad
_COLS = LAYOUT.center[_PAD, 2].reshape(5, 3)[0]  # +5.6, 0, -5.6 mm
_PLUS, _MINUS = int(np.argmax(_COLS)), int(np.argmin(_COLS))
_SIDE_P, _SIDE_N = LAYOUT.region.index("side(+z)"), LAYOUT.region.index("side(-z)")

contact = st.fixed_dictionaries(
    {
        "normal": st.floats(0.2, 40.0),
        "z_c": st.floats(-8.0, 8.0),
        "x_b": st.floats(5.0, 29.5),
        "length": st.floats(1.0, 20.0),
        "tilt": st.floats(-0.12, 0.12),
        "torque": st.floats(-0.5, 0.5),
        "sigma": st.floats(1.8, 2.4),
        "axial": st.floats(0.0, 1.0),
    }
)


def forces_of(shape, c, **over):
    c = {**c, **over}
    a = lambda k: np.array([c[k]], dtype=np.float64)  # noqa: E731
    return contact_forces(
        shape, a("normal"), a("z_c"), a("x_b") - a("length"), a("x_b"), a("tilt"), a("torque"), a("sigma"), a("axial")
    )[0]


@SETTINGS
@given(shape=st.sampled_from(["cylinder", "tapered", "bar"]), c=contact)
def test_contact_forces_are_nonnegative_and_finite(shape, c):
    f = forces_of(shape, c)
    assert f.shape == (N_CELLS,)
    assert np.all(np.isfinite(f)) and np.all(f >= 0.0)


@SETTINGS
@given(c=contact, tau=st.floats(0.002, 0.5))
def test_bar_pressure_tilts_toward_the_torque(c, tau):
    cols = lambda f: f[_PAD].reshape(5, 3).sum(axis=0)  # noqa: E731
    pos, neg, zero = (forces_of("bar", c, torque=t) for t in (tau, -tau, 0.0))
    assert cols(pos)[_PLUS] > cols(pos)[_MINUS]
    assert cols(neg)[_PLUS] < cols(neg)[_MINUS]
    assert cols(zero)[_PLUS] == pytest.approx(cols(zero)[_MINUS], rel=1e-12, abs=1e-15)
    assert pos[_SIDE_P] > pos[_SIDE_N] and neg[_SIDE_P] < neg[_SIDE_N]
    # mirror symmetry: -tau is +tau seen with z flipped
    assert np.allclose(cols(pos), cols(neg)[::-1])
    # the moment redistributes the pad's load, it does not add to it
    rows = lambda f: f[_PAD].reshape(5, 3).sum(axis=1)  # noqa: E731
    assert np.allclose(rows(pos), rows(zero)) and np.allclose(rows(neg), rows(zero))


@SETTINGS
@given(seed=seeds, ring=st.floats(0.005, 0.3), thg=st.floats(0.0, 2.0))
def test_fan_both_fingers_feel_the_moment_on_the_same_local_side(seed, ring, thg):
    spec = KNOBS["fan"]
    rng = np.random.default_rng(seed)
    knob = draw_knob_params(spec, rng)
    tac = Tactile(spec, [draw_grasp_params(spec, rng)], {k: np.array([v]) for k, v in knob.items()})
    for r in (ring, -ring):
        f = tac.forces(np.array([thg]), np.array([r]))[0]
        assert np.all(f >= 0.0) and np.all(np.isfinite(f))
        for finger in (0, 1):
            pad = f[finger * N_CELLS : (finger + 1) * N_CELLS][_PAD].reshape(5, 3).sum(axis=0)
            assert (pad[_PLUS] > pad[_MINUS]) == (r > 0)


@SETTINGS
@given(knob=knobs, seed=seeds, ring=st.floats(-0.3, 0.3), thg=st.floats(-0.5, 3.0))
def test_tactile_forces_nonnegative(knob, seed, ring, thg):
    spec = KNOBS[knob]
    rng = np.random.default_rng(seed)
    kp = draw_knob_params(spec, rng)
    tac = Tactile(spec, [draw_grasp_params(spec, rng)], {k: np.array([v]) for k, v in kp.items()})
    f = tac.forces(np.array([thg]), np.array([ring]))
    assert f.shape == (1, N_TAXELS) and np.all(np.isfinite(f)) and np.all(f >= 0.0)


# ------------------------------------------------------------------------ chance controller
@SETTINGS
@given(knob=knobs, seed=seeds, n=st.integers(1, 16))
def test_chance_controller_always_stops_and_goes_through_the_phases(knob, seed, n):
    spec = KNOBS[knob]
    ctrl = ChanceController(knob, seed)
    ctrl.reset(n)
    longest = 12 + int(np.ceil(spec.chance_rotation_deg[1] / spec.rotation_speed_dps / 0.05)) + 1
    acts = np.stack([ctrl.act(np.zeros((n, 44))) for _ in range(longest + 5)], axis=1)  # [n, T]
    assert acts.dtype == np.int64
    for a in acts:
        assert np.all(np.diff(a) >= 0)  # phases in order, never back
        assert set(a.tolist()) == {0, 1, 2}  # every phase reached
        assert a[0] == 0 and a[-1] == 2
        assert 4 <= np.count_nonzero(a == 0) <= 12
        assert np.flatnonzero(a == 2)[0] < longest
    ctrl.reset(1)
    assert isinstance(ctrl.act(np.zeros(44)), int)
    with pytest.raises(ValueError):
        ctrl.act(np.zeros((3, 44)))


def test_chance_controller_is_deterministic_for_a_seed():
    a, b, c = (ChanceController("fan", s) for s in (5, 5, 6))
    for x in (a, b, c):
        x.reset(20)
    assert np.array_equal(a.rotate, b.rotate) and np.array_equal(a.hold, b.hold)
    assert not np.array_equal(a.rotate, c.rotate)


# ------------------------------------------------------------------ episode lengths and ends
@settings(max_examples=25, deadline=None)
@given(knob=knobs, seed=seeds, n=st.integers(1, 10))
def test_episode_lengths_consistent_with_termination(knob, seed, n):
    sim = BatchSim(knob, [seed + i for i in range(n)])
    policy = ChanceController(knob, seed)
    obs = sim.reset()
    policy.reset(n)
    ended = np.full(n, -1)
    how = [None] * n
    while not sim.done.all():
        live = ~sim.done
        obs, _, term, trunc = sim.step(np.where(live, policy.act(obs), 0))
        assert not np.any((term | trunc) & ~live)  # only a running episode can end
        assert not np.any(term & trunc)
        for b in np.flatnonzero(term | trunc):
            ended[b], how[b] = sim.t, "term" if term[b] else "trunc"
    assert np.all(ended >= 1) and np.all(ended <= sim.max_steps)
    for b in range(n):
        reason = sim.failure[b]
        assert sim.success[b] == (reason is None)
        if how[b] == "trunc":
            assert ended[b] == sim.max_steps and reason == "timeout"
        elif reason in ("slip", "near_breaking"):
            # these end the episode at once, in the step where they happen
            assert sim.stop_step[b] < 0 or ended[b] <= sim.stop_step[b] + sim.settle_steps - 1
        else:
            assert ended[b] == sim.stop_step[b] + sim.settle_steps - 1
    # the same through rollout: lengths = last row + 1, padding is zero
    out = rollout(BatchSim(knob, [seed + i for i in range(n)]), ChanceController(knob, seed))
    assert np.array_equal(out["lengths"], ended + 1)
    t = np.arange(out["actions"].shape[1])[None]
    pad = t >= out["lengths"][:, None]
    assert not out["actions"][pad].any() and not out["rewards"][pad].any()
    assert not out["obs"][pad].any()
    for k in TRUTH_STEP_KEYS:
        assert not out[k][pad].any()
    for b in range(n):
        a = out["actions"][b, : out["lengths"][b]]
        assert a[0] == 0 and np.all(np.diff(a) >= 0)
        if out["failure"][b] not in ("slip", "near_breaking"):
            assert np.all(a[-sim.settle_steps :] == 2) and 1 in a  # hold, rotate, stop


def test_failure_names():
    named = "slip near_breaking wall_push excessive_rotation second_click stuck insufficient_rotation"
    assert set(FAILURES) >= set(named.split())


@SETTINGS
@given(shape=st.sampled_from(["cylinder", "tapered", "bar"]), c=contact)
def test_mirror_cells_map_a_contact_onto_its_mirror_image(shape, c):
    """`mirror_cells` is the layout's symmetry across the pad's midline, and `contact_forces` has it too."""
    from haptic_click.sim.fingertip import MIRROR_Z, mirror_cells

    mirror = mirror_cells()
    f = forces_of(shape, c)
    image = forces_of(shape, c, z_c=-c["z_c"], torque=-c["torque"])
    assert np.allclose(image, f[mirror], rtol=1e-9, atol=1e-12)
    assert np.array_equal(mirror[mirror], np.arange(N_CELLS))  # an involution
    assert mirror[_SIDE_P] == _SIDE_N and mirror[LAYOUT.region.index("back")] == LAYOUT.region.index("back")
    assert np.array_equal(MIRROR_Z, np.concatenate([mirror, mirror + N_CELLS]))


def test_mirror_cells_refuse_an_asymmetric_layout():
    from haptic_click.sim.fingertip import mirror_cells

    center = LAYOUT.center.copy()
    center[7, 2] += 0.5
    lopsided = FingertipLayout(LAYOUT.region, center, LAYOUT.size, LAYOUT.normal, LAYOUT.counts_per_n)
    with pytest.raises(RuntimeError, match="not symmetric"):
        mirror_cells(lopsided)
    gains = LAYOUT.counts_per_n.copy()
    gains[1] = 500.0
    uneven = FingertipLayout(LAYOUT.region, LAYOUT.center, LAYOUT.size, LAYOUT.normal, gains)
    with pytest.raises(RuntimeError, match="not symmetric"):
        mirror_cells(uneven)
