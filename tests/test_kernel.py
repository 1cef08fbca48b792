"""The compiled kernel (numba) against the numpy reference, and the kernel's choice and validation."""

import numpy as np
import pytest

from haptic_click.sim import BatchSim, ChanceController, rollout
from haptic_click.sim.batch import TRUTH_STEP_KEYS
from haptic_click.sim.knobs import KNOBS
from haptic_click.sim.physics import KnobDynamics, draw_knob_params
from haptic_click.sim.seeding import episode_seeds

KNOB_NAMES = sorted(KNOBS)


def run(knob: str, kernel: str, n: int, seed: int = 5) -> dict[str, np.ndarray]:
    sim = BatchSim(knob, episode_seeds(seed, "collect", 0, n), kernel=kernel)
    return rollout(sim, ChanceController(sim.spec, episode_seeds(seed, "controller", 0, n)))


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_kernel_gives_the_reference_episodes(knob):
    n = 1000
    ref, got = run(knob, "numpy", n), run(knob, "numba", n)
    # the episodes carry the current per-episode uncertainty, and the sample has every outcome
    for key in ("free_travel_deg", "speed_dps", "k_s"):
        assert np.ptp(ref[key]) > 0.2 * np.abs(ref[key]).mean(), key
    assert 0.1 < ref["success"].mean() < 0.9
    assert len(set(ref["failure"]) - {""}) >= 2
    assert np.abs(got["obs"] - ref["obs"]).max() <= 1e-9
    for key in ("rewards", "actions", "lengths", "success", "failure", "click_step", "stop_step"):
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
    for key in TRUTH_STEP_KEYS:  # the physics is the reference's to the last bit
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)


def _pair(make):
    return make("numpy"), make("numba")


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_substeps_are_bit_for_bit(knob):
    """Slips, wall pushes and stops: the compiled substeps repeat every floating-point operation."""
    spec, b = KNOBS[knob], 64
    rngs = [np.random.default_rng(i) for i in range(b)]
    params = [draw_knob_params(spec, r) for r in rngs]
    ref, got = _pair(lambda k: KnobDynamics(spec, params, k))
    pick = np.random.default_rng(1)
    boost = pick.uniform(0.5, 8.0, b)  # fast wrists slip, long turns reach the wall
    ref.p["speed"] = got.p["speed"] = ref.p["speed"] * boost
    slipped = wall = 0
    for step in range(120):
        rotate, active = pick.random(b) < 0.8, pick.random(b) < 0.95
        a, c = ref.advance(rotate, active), got.advance(rotate, active)
        for key in a:
            np.testing.assert_array_equal(c[key], a[key], err_msg=f"{key} at step {step}")
        np.testing.assert_array_equal(got.state, ref.state)
        np.testing.assert_array_equal(got.slipping, ref.slipping)
        slipped += a["slipped"].sum()
        wall += (a["wall_max"] > 0).sum()
    assert slipped > 0 and wall > 0


def test_environment_variable_selects_the_kernel(monkeypatch):
    monkeypatch.setenv("HAPTIC_CLICK_KERNEL", "numpy")
    assert BatchSim("fan", [0]).kernel == "numpy"
    assert BatchSim("fan", [0], kernel="numba").kernel == "numba"  # the argument wins
    monkeypatch.delenv("HAPTIC_CLICK_KERNEL")
    assert BatchSim("fan", [0]).kernel == "numba"


def test_unknown_kernels_are_one_line_errors(monkeypatch):
    with pytest.raises(ValueError, match=r"^kernel must be 'numba' or 'numpy', got 'cuda'$"):
        BatchSim("fan", [0], kernel="cuda")
    monkeypatch.setenv("HAPTIC_CLICK_KERNEL", "fortran")
    with pytest.raises(ValueError, match=r"^\$HAPTIC_CLICK_KERNEL must be 'numba' or 'numpy', got 'fortran'$"):
        BatchSim("fan", [0])


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_noise_drawn_ahead_equals_noise_drawn_per_read(kernel):
    """Seeds (private generators) and the same seeds' generators handed in (shared with the caller) agree."""
    seeds = list(range(6))
    a = BatchSim("speaker", seeds, kernel=kernel)
    b = BatchSim("speaker", [np.random.default_rng(s) for s in seeds], kernel=kernel)
    np.testing.assert_array_equal(a.reset(), b.reset())
    for t in range(60):
        act = np.full(6, 0 if t < 4 else (1 if t < 20 + 2 * np.arange(6).max() else 2))
        for x, y in zip(a.step(act), b.step(act)):
            np.testing.assert_array_equal(x, y)


def test_callers_generators_are_where_numpys_draws_leave_them():
    """Generators shared with the caller (PCG64 or another bit generator) are drawn read by read:
    drawing from them between steps, the episodes and the generators are the reference's."""
    makers = [np.random.default_rng, lambda s: np.random.Generator(np.random.Philox(s))]
    runs = {}
    for kernel in ("numba", "numpy"):
        gens = [makers[s % 2](s) for s in range(4)]
        sim = BatchSim("fan", gens, kernel=kernel)
        frames, extra = [sim.reset()], []
        for t in range(40):
            frames.append(sim.step(np.full(4, 0 if t < 4 else (1 if t < 30 else 2)))[0])
            extra.append([g.random() for g in gens[::3]])  # the caller draws from two of them
        runs[kernel] = (np.stack(frames), np.array(extra), np.array([g.random(5) for g in gens]))
    np.testing.assert_array_equal(runs["numba"][0], runs["numpy"][0])
    np.testing.assert_array_equal(runs["numba"][1], runs["numpy"][1])
    np.testing.assert_array_equal(runs["numba"][2], runs["numpy"][2])  # the generators' next draws


def test_lent_generators_are_handed_back_after_their_last_read():
    """`draw_ahead`: the kernels' state of a lent generator is put back when its episode ends."""
    states = {}
    for kernel in ("numba", "numpy"):
        gens = [np.random.default_rng(s) for s in range(3)]
        sim = BatchSim("stirrer", gens, kernel=kernel, draw_ahead=True)
        sim.reset()
        for t in range(12):
            sim.step(np.array([0 if t < 3 else 2, 0, 0]))  # episode 0 stops and ends
        ended = bool(sim.done[0])
        sim.sync_generators()
        states[kernel] = (ended, [g.bit_generator.state for g in gens])
    assert states["numba"][0] and states["numba"] == states["numpy"]


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_reset_rows_starts_the_seeds_episode_and_leaves_the_others(kernel):
    plan = lambda t: np.full(4, 0 if t < 3 else (1 if t < 25 else 2))  # noqa: E731
    sim, twin = BatchSim("stirrer", [0, 1, 2, 3], kernel=kernel), BatchSim("stirrer", [0, 1, 2, 3], kernel=kernel)
    sim.reset(), twin.reset()
    for t in range(8):
        sim.step(plan(t)), twin.step(plan(t))
    fresh = BatchSim("stirrer", [7, 9], kernel=kernel)
    np.testing.assert_array_equal(sim.reset_rows([2, 0], [7, 9]), fresh.reset())
    for t in range(40):
        act = plan(t + 8)
        act[[2, 0]] = plan(t)[:2]
        o, r, te, tr = sim.step(act)
        o2, r2, te2, tr2 = twin.step(plan(t + 8))
        o3, r3, te3, tr3 = fresh.step(plan(t)[:2])
        np.testing.assert_array_equal(o[[1, 3]], o2[[1, 3]])
        np.testing.assert_array_equal(r[[1, 3]], r2[[1, 3]])
        np.testing.assert_array_equal(o[[2, 0]], o3)
        np.testing.assert_array_equal(r[[2, 0]], r3)
        np.testing.assert_array_equal(te[[2, 0]], te3)
    assert list(sim.click_step[[2, 0]]) == list(fresh.click_step)


def test_reset_rows_validates_its_arguments():
    sim = BatchSim("fan", [0, 1, 2])
    with pytest.raises(RuntimeError, match="reset"):
        sim.reset_rows([0], [5])
    sim.reset()
    for rows, seeds in (([0, 0], [5, 6]), ([3], [5]), ([-1], [5]), ([0, 1], [5])):
        with pytest.raises(ValueError, match=r"^rows must be distinct indices in \[0, 3\)"):
            sim.reset_rows(rows, seeds)


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_every_step_output_is_the_references(knob):
    """Step by step, both kernels return the same frames, labels, ends, truth (finished episodes too),
    period summaries and episode records, with private and shared generators mixed and rows restarted."""
    n = 24
    seeds = lambda: [s if s % 3 else np.random.default_rng(s) for s in range(n)]  # noqa: E731
    ref, got = BatchSim(knob, seeds(), max_steps=70, kernel="numpy"), BatchSim(knob, seeds(), max_steps=70)
    np.testing.assert_array_equal(got.reset(), ref.reset())
    pick = np.random.default_rng(3)
    stop_at = pick.integers(10, 60, n)
    for t in range(90):
        act = np.where(t < 4, 0, np.where(t < stop_at, 1, 2))
        a, b = ref.step(act), got.step(act)
        for x, y in zip(a, b):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(y, x)
        live = ~ref.done | b[2] | b[3]  # running in this step
        pa, pb = ref.period, got.period
        for key in pa:
            np.testing.assert_array_equal(pb[key][live], pa[key][live], err_msg=key)
        for key in TRUTH_STEP_KEYS:
            np.testing.assert_array_equal(got.truth[key], ref.truth[key], err_msg=f"{key} at step {t}")
        for key in ("phase", "code", "success", "clicked", "click_step", "stop_step", "ep_t", "done"):
            np.testing.assert_array_equal(getattr(got, key), getattr(ref, key), err_msg=key)
        if t == 45:  # restart some finished and some running episodes
            rows = [0, 5, 7]
            new = [100, np.random.default_rng(101), 102]
            new2 = [100, np.random.default_rng(101), 102]
            np.testing.assert_array_equal(got.reset_rows(rows, new), ref.reset_rows(rows, new2))
            stop_at[rows] = t + 1 + 30
    assert ref.done.any() and ref.success.any() and (ref.code > 0).any()


def test_failure_codes_follow_the_failure_names():
    from haptic_click.sim import kernel
    from haptic_click.sim.physics import FAILURES

    names = {
        "slip": "SLIP",
        "near_breaking": "NEAR_BREAKING",
        "wall_push": "WALL_PUSH",
        "excessive_rotation": "EXCESSIVE",
        "second_click": "SECOND_CLICK",
        "stuck": "STUCK",
        "insufficient_rotation": "INSUFFICIENT",
        "timeout": "TIMEOUT",
    }
    assert [getattr(kernel, names[f]) for f in FAILURES] == list(range(1, len(FAILURES) + 1))


def test_detent_tables_are_the_full_evaluation():
    """The tables evaluated on each episode's support window equal the whole-grid evaluation: the
    wells bit for bit, the switches to 2 ulp (numpy's vectorised ``x ** 1.5`` differs from the
    compiled kernel's libm power in the last bit on some CPUs, e.g. 54 of 1001 values on an AMD EPYC)."""
    from haptic_click.sim.knobs import switch_torque, wells_torque
    from haptic_click.sim.physics import _GRID, detent_tables

    for knob in KNOB_NAMES:
        spec = KNOBS[knob]
        params = [draw_knob_params(spec, np.random.default_rng(s)) for s in range(300)]
        for p, table in zip(params, detent_tables(spec, params)):
            if spec.mechanism == "switch":
                full = switch_torque(
                    _GRID, p["click_start"], p["click_width"], p["peak_fraction"], p["detent_peak"], p["snap"]
                )
            else:
                full = wells_torque(
                    _GRID - p["free_travel"], p["spacing"], p["capture"], p["detent_peak"], p["snap"], spec.n_wells
                )
            if spec.mechanism == "switch":
                np.testing.assert_array_max_ulp(table, full, maxulp=2)
                assert np.array_equal(table == 0, full == 0)  # the same support, exactly
            else:
                np.testing.assert_array_equal(table.view(np.int64), full.view(np.int64))


@pytest.mark.parametrize("knob", KNOB_NAMES)
def test_batched_draws_are_each_generators_draws(knob):
    """One uniform block per episode gives each episode's knob, grasp and sensor draws bit for bit,
    and leaves its generator where the per-episode draws leave it."""
    from haptic_click.sim.batch import draw_episode
    from haptic_click.sim.draws import draw_batch

    spec = KNOBS[knob]
    mine, theirs = [np.random.default_rng(s) for s in range(40)], [np.random.default_rng(s) for s in range(40)]
    batch = draw_batch(draw_episode, spec, mine)
    for b, rng in enumerate(theirs):
        for got, want in zip(batch, draw_episode(spec, rng)):
            assert set(got) == set(want)
            for key, value in want.items():
                assert np.asarray(got[key][b]).tobytes() == np.asarray(value, dtype=np.float64).tobytes(), key
        assert mine[b].random() == rng.random()
    assert len(set(batch[0]["direction"])) == (2 if spec.mechanism == "switch" else 1)


def test_reused_step_arrays_give_the_same_episodes():
    """`reuse_arrays`: one pair of label and truth arrays for every step, the same episodes (KnobEnv's)."""
    import gymnasium as gym

    a, b = BatchSim("speaker", [3, 4]), BatchSim("speaker", [3, 4], reuse_arrays=True)
    np.testing.assert_array_equal(a.reset(), b.reset())
    tables = b._step_arrays
    for t in range(50):
        act = np.full(2, 0 if t < 5 else (1 if t < 30 else 2))
        for x, y in zip(a.step(act), b.step(act)):
            np.testing.assert_array_equal(x, y)
        assert a.truth.keys() == b.truth.keys() and all(np.array_equal(a.truth[k], b.truth[k]) for k in a.truth)
        assert b._truth_tables[0] is tables[0] and b._truth_tables[1] is tables[1]
    env = gym.make("haptic_click/Speaker-v0").unwrapped
    env.reset(seed=0)
    env.step(0)
    assert env.sim.reuse_arrays and env.sim._truth_tables[0] is env.sim._step_arrays[0]


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_a_copied_simulator_continues_the_same_episodes(kernel):
    """`copy.deepcopy` of a running `BatchSim` is the whole state: stepped with the same actions, the
    copy gives the original's frames, labels and truth (what `bench/forecast_ceiling.py` relies on)."""
    import copy

    sim = BatchSim("fan", episode_seeds(3, "tune", 0, 6), kernel=kernel)
    ctrl = ChanceController("fan", episode_seeds(3, "controller", 0, 6))
    obs = sim.reset()
    ctrl.reset(sim.n)
    for _ in range(25):
        obs, *_ = sim.step(ctrl.act(obs))
    twin = copy.deepcopy(sim)
    for _ in range(40):
        a = ctrl.act(obs)
        mine, theirs = sim.step(a), twin.step(a.copy())
        for x, y in zip(mine, theirs):
            np.testing.assert_array_equal(x, y)
        for k in TRUTH_STEP_KEYS:
            np.testing.assert_array_equal(sim.truth[k], twin.truth[k])
        obs = mine[0]
