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
