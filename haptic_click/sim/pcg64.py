"""numpy's default bit generator (PCG64) and its standard normal draws, compiled: the same stream.

`numpy.random.default_rng` is a `Generator` over `PCG64`: a 128-bit linear congruential
state, advanced by `state = state * MULTIPLIER + inc (mod 2**128)` and then output through
XSL-RR (the xor of its halves rotated by its top 6 bits). `Generator.standard_normal` turns
the 64-bit outputs into normal doubles by the 256-layer ziggurat (its tables are numba's
copies of numpy's, `numba.np.random._constants`). `standard_normals` repeats both, so the
kernels draw a simulated episode's sensor noise themselves, from the state of that episode's
generator, and the draws are numpy's bit for bit (`tests/test_pcg64.py` checks millions, and
that the state ends where numpy's does). numba's own `Generator` support gives the same
values through a call per 64-bit output, about twice numpy's time; here a read's 88 draws take
about 0.3 µs inside the kernel, numpy's `standard_normal(88)` about 1.7 µs.

The state of one generator is a row of 4 uint64: the state's high and low words, then the
increment's (`pcg_state`, `set_pcg_state` move it between a `Generator` and such a row).
`seeded_states` computes the state `default_rng(seed)` starts from, from the seed sequence's
pool (`seed_sequence`), without making the generator; `uniform_doubles` are its `random()` draws;
`seeded_generators` walks one generator through many seeds' starts.
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np
from llvmlite import ir
from numba import int64, njit, types, uint64
from numba.extending import intrinsic
from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r

MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645
"""PCG64's 128-bit LCG multiplier (numpy's `PCG64`)."""
_KI = np.asarray(ki_double, dtype=np.uint64)
_WI = np.asarray(wi_double, dtype=np.float64)
_FI = np.asarray(fi_double, dtype=np.float64)
_NOR_R, _NOR_INV_R = float(ziggurat_nor_r), float(ziggurat_nor_inv_r)
_MASK64 = 2**64 - 1


def is_pcg64(generator: np.random.Generator) -> bool:
    """Whether `generator` draws from a `PCG64` bit generator (the kernels can draw its stream)."""
    return type(generator.bit_generator) is np.random.PCG64


def pcg_state(generator: np.random.Generator) -> np.ndarray:
    """[4] uint64: the PCG64 state of `generator` (state high, low; increment high, low).

    Raises:
        ValueError: its bit generator is not `PCG64`.
    """
    if not is_pcg64(generator):
        raise ValueError(f"expected a Generator over PCG64, got one over {type(generator.bit_generator).__name__}")
    s = generator.bit_generator.state["state"]
    a, c = s["state"], s["inc"]
    return np.array([a >> 64, a & _MASK64, c >> 64, c & _MASK64], dtype=np.uint64)


def seed_sequence(seed) -> np.random.SeedSequence | None:
    """The `SeedSequence` that `default_rng(seed)` seeds its PCG64 from, if the kernels can seed from it.

    Returns:
        it for an int (>= 0), None (fresh entropy) or a `SeedSequence` of the default pool size;
        None for anything else (a generator, a bit generator, a list of ints), which
        `default_rng` must handle.
    """
    if seed is None or isinstance(seed, (int, np.integer)):
        return np.random.SeedSequence(seed)
    if isinstance(seed, np.random.SeedSequence) and seed.pool_size == 4:
        return seed
    return None


def seeded_generators(seeds) -> Iterator[np.random.Generator] | None:
    """One `Generator`, set in turn to where `default_rng(s)` starts for each seed (an iterator).

    About 6 µs a seed cheaper than making its generator. Use each before taking the next:
    ``for rng in seeded_generators(seeds): ...``.

    Returns:
        the iterator, or None unless `seed_sequence` takes every seed.
    """
    seqs = [seed_sequence(s) for s in seeds]
    if any(q is None for q in seqs):
        return None
    states = np.empty((len(seqs), 4), np.uint64)
    if seqs:
        seeded_states(np.stack([q.pool for q in seqs]), states)
    return _walk(states)


def _walk(states: np.ndarray) -> Iterator[np.random.Generator]:
    """One generator over a PCG64, given each state of `states` [n, 4] in turn (no buffered 32 bits)."""
    generator = np.random.Generator(np.random.PCG64(0))
    for row in states:
        generator.bit_generator.state = {"bit_generator": "PCG64", **_state_dict(row), "has_uint32": 0, "uinteger": 0}
        yield generator


def _state_dict(row: np.ndarray) -> dict:
    """The ``"state"`` entry of `PCG64.state` for the state row `row` [4] uint64."""
    hi, lo, inc_hi, inc_lo = (int(v) for v in row)
    return {"state": {"state": (hi << 64) | lo, "inc": (inc_hi << 64) | inc_lo}}


def set_pcg_state(generator: np.random.Generator, row: np.ndarray) -> None:
    """Put the PCG64 state `row` [4] uint64 into `generator` (its buffered 32-bit draw is kept)."""
    generator.bit_generator.state = {**generator.bit_generator.state, **_state_dict(row)}


@intrinsic
def _lcg(typingctx, hi, lo, inc_hi, inc_lo):
    """The 128-bit LCG step `state * MULTIPLIER + inc (mod 2**128)` in LLVM's 128-bit integers.

    Takes and returns the state as (high, low) uint64 words; the compiler emits the three
    multiplies and the carry chain of the 128-bit arithmetic.
    """
    sig = types.UniTuple(types.uint64, 2)(types.uint64, types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        wide, narrow = ir.IntType(128), ir.IntType(64)
        shift = ir.Constant(wide, 64)

        def join(high, low):
            return builder.or_(builder.shl(builder.zext(high, wide), shift), builder.zext(low, wide))

        state = builder.add(builder.mul(join(args[0], args[1]), ir.Constant(wide, MULTIPLIER)), join(args[2], args[3]))
        new_hi, new_lo = builder.trunc(builder.lshr(state, shift), narrow), builder.trunc(state, narrow)
        return context.make_tuple(builder, signature.return_type, (new_hi, new_lo))

    return sig, codegen


@njit
def _advance(hi, lo, inc_hi, inc_lo):
    """One PCG64 step: the new state (hi, lo) and its XSL-RR output (uint64)."""
    hi2, lo2 = _lcg(hi, lo, inc_hi, inc_lo)
    x = hi2 ^ lo2
    r = hi2 >> uint64(58)
    return hi2, lo2, (x >> r) | (x << ((uint64(0) - r) & uint64(63)))


@njit
def _double(u):
    """numpy's `next_double`: the top 53 bits of an output as a double in [0, 1)."""
    return int64(u >> uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def standard_normals(pcg, b, out):
    """Fill `out` [n] with the next n `standard_normal()` draws of generator row `b` of `pcg` (advanced).

    Args:
        pcg: [B, 4] uint64 PCG64 states (row b updated).
        b: the row.
        out: [n] float64.
    """
    ki, wi, fi = _KI, _WI, _FI
    hi, lo, inc_hi, inc_lo = pcg[b, 0], pcg[b, 1], pcg[b, 2], pcg[b, 3]
    for i in range(out.shape[0]):
        while True:
            hi, lo, r = _advance(hi, lo, inc_hi, inc_lo)
            idx = r & uint64(0xFF)
            r >>= uint64(8)
            rabs = (r >> uint64(1)) & uint64(0x000FFFFFFFFFFFFF)
            # the sign without a branch (a coin flip mispredicts half the time): times +-1 is exact
            x = (int64(rabs) * wi[idx]) * (1.0 - 2.0 * float(r & uint64(1)))
            if rabs < ki[idx]:
                break  # 99.3 % of draws
            if idx == 0:  # the tail beyond the base layer
                while True:
                    hi, lo, u = _advance(hi, lo, inc_hi, inc_lo)
                    xx = -_NOR_INV_R * math.log1p(-_double(u))
                    hi, lo, u = _advance(hi, lo, inc_hi, inc_lo)
                    yy = -math.log1p(-_double(u))
                    if yy + yy > xx * xx:
                        x = -(_NOR_R + xx) if (rabs >> uint64(8)) & uint64(1) else _NOR_R + xx
                        break
                break
            hi, lo, u = _advance(hi, lo, inc_hi, inc_lo)
            if (fi[idx - 1] - fi[idx]) * _double(u) + fi[idx] < math.exp(-0.5 * x * x):
                break
        out[i] = x
    pcg[b, 0], pcg[b, 1] = hi, lo


_INIT_B, _MULT_B = np.uint64(0x8B51F9DD), np.uint64(0x58F38DED)
"""`numpy.random.SeedSequence.generate_state`'s hash constants (32-bit)."""


@njit(cache=True)
def seeded_states(pools, out):
    """The PCG64 states of `numpy.random.PCG64(seed_seq)` for seed sequences with these pools.

    `PCG64` takes 4 uint64 words from `seed_seq.generate_state(4, np.uint64)` (8 hashed 32-bit
    words of the pool, in little-endian pairs): the first two are the initial state, the last
    two the stream (increment `2 * stream + 1`); it steps, adds the initial state and steps.

    Args:
        pools: [B, 4] uint32, each `SeedSequence.pool`.
        out: [B, 4] uint64 out: the states (state high, low; increment high, low).
    """
    mask = uint64(0xFFFFFFFF)
    words = np.empty(8, np.uint64)
    for b in range(pools.shape[0]):
        h = _INIT_B
        for i in range(8):
            v = (uint64(pools[b, i % 4]) ^ h) & mask
            h = (h * _MULT_B) & mask
            v = (v * h) & mask
            words[i] = v ^ (v >> uint64(16))
        seed_hi, seed_lo = words[0] | (words[1] << uint64(32)), words[2] | (words[3] << uint64(32))
        stream_hi, stream_lo = words[4] | (words[5] << uint64(32)), words[6] | (words[7] << uint64(32))
        inc_hi, inc_lo = (stream_hi << uint64(1)) | (stream_lo >> uint64(63)), (stream_lo << uint64(1)) | uint64(1)
        hi, lo, _ = _advance(uint64(0), uint64(0), inc_hi, inc_lo)
        lo2 = lo + seed_lo
        hi = hi + seed_hi + (uint64(1) if lo2 < lo else uint64(0))
        hi, lo, _ = _advance(hi, lo2, inc_hi, inc_lo)
        out[b, 0], out[b, 1], out[b, 2], out[b, 3] = hi, lo, inc_hi, inc_lo


@njit(cache=True)
def uniform_doubles(pcg, rows, out):
    """Fill `out[b]` with the next `random()` draws of generator row `b` of `pcg`, for b in `rows` (advanced).

    Args:
        pcg: [B, 4] uint64 PCG64 states. rows: [R] int64. out: [B, n] float64 (the other rows untouched).
    """
    for j in range(rows.shape[0]):
        b = rows[j]
        hi, lo, inc_hi, inc_lo = pcg[b, 0], pcg[b, 1], pcg[b, 2], pcg[b, 3]
        for i in range(out.shape[1]):
            hi, lo, u = _advance(hi, lo, inc_hi, inc_lo)
            out[b, i] = _double(u)
        pcg[b, 0], pcg[b, 1] = hi, lo
