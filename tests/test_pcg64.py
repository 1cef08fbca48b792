"""The compiled PCG64 normals (`sim.pcg64`) against numpy's `Generator.standard_normal`, bit for bit."""

import numpy as np
import pytest

from haptic_click.sim.pcg64 import is_pcg64, pcg_state, set_pcg_state, standard_normals


def test_standard_normals_are_numpys_stream_and_state():
    # 200 generators x 25 000 draws: about 35 000 draws take the ziggurat's slow paths (0.7 %),
    # among them the tail beyond the base layer
    rows = np.empty((200, 4), np.uint64)
    gens = [np.random.default_rng(np.random.SeedSequence([7, s], spawn_key=(s,))) for s in range(200)]
    for b, g in enumerate(gens):
        rows[b] = pcg_state(g)
    out = np.empty(25_000)
    tails = 0
    for b, g in enumerate(gens):
        standard_normals(rows, b, out)
        ref = g.standard_normal(25_000)
        assert np.array_equal(out, ref), b
        assert np.array_equal(rows[b], pcg_state(g)), b  # the state ends where numpy's does
        tails += int(np.sum(np.abs(ref) > 3.6541528853610088))
    assert tails > 0  # the tail path was taken and matched


def test_draws_continue_a_used_generator_and_go_back():
    g, ref = np.random.default_rng(5), np.random.default_rng(5)
    g.random(3), ref.random(3)
    g.integers(0, 2**32, dtype=np.uint32), ref.integers(0, 2**32, dtype=np.uint32)  # a buffered 32-bit half
    row = pcg_state(g)[None].copy()
    out = np.empty(1000)
    standard_normals(row, 0, out)
    assert np.array_equal(out, ref.standard_normal(1000))
    set_pcg_state(g, row[0])
    assert g.bit_generator.state == ref.bit_generator.state  # the buffered half is kept
    assert np.array_equal(g.random(5), ref.random(5))
    before = row.copy()
    standard_normals(row, 0, out[:0])  # no draw: the state stays
    assert np.array_equal(row, before)


def test_only_pcg64_generators_are_drawn_here():
    assert is_pcg64(np.random.default_rng(0))
    assert not is_pcg64(np.random.Generator(np.random.Philox(0)))
    with pytest.raises(ValueError, match="PCG64"):
        pcg_state(np.random.Generator(np.random.MT19937(0)))


def test_seeded_states_are_pcg64s_seeding():
    from haptic_click.sim.pcg64 import seeded_states
    from haptic_click.sim.seeding import episode_seeds

    seqs = episode_seeds(3, "collect", 0, 300) + episode_seeds(2**40 + 5, "controller", 10**6, 10**6 + 50)
    seqs += [np.random.SeedSequence(s) for s in (0, 1, 2**32, 2**70 + 3)] + [np.random.SeedSequence()]
    out = np.empty((len(seqs), 4), np.uint64)
    seeded_states(np.stack([s.pool for s in seqs]), out)
    for b, s in enumerate(seqs):
        assert np.array_equal(out[b], pcg_state(np.random.default_rng(s))), b


def test_uniform_doubles_are_random():
    from haptic_click.sim.pcg64 import uniform_doubles

    gens = [np.random.default_rng(s) for s in range(20)]
    rows = np.stack([pcg_state(g) for g in gens])
    out = np.zeros((20, 1000))
    uniform_doubles(rows, np.array([4, 0, 17]), out)
    assert not out[1].any()
    for b in (4, 0, 17):
        assert np.array_equal(out[b], gens[b].random(1000))
        assert np.array_equal(rows[b], pcg_state(gens[b]))
    assert np.array_equal(rows[1], pcg_state(gens[1]))  # rows not asked for stay


def test_seeded_generators_start_where_default_rng_does():
    from haptic_click.sim.pcg64 import seeded_generators
    from haptic_click.sim.seeding import episode_seeds

    seeds = episode_seeds(1, "controller", 5, 40) + [3, np.uint32(9)]
    got = [(g.integers(4, 13), g.uniform(2.0, 5.0), g.standard_normal()) for g in seeded_generators(seeds)]
    ref = [(g.integers(4, 13), g.uniform(2.0, 5.0), g.standard_normal()) for g in map(np.random.default_rng, seeds)]
    assert got == ref
    assert seeded_generators([np.random.default_rng(0)]) is None
    assert seeded_generators([np.random.SeedSequence(0, pool_size=8)]) is None
