"""numpy's default bit generator (PCG64) and its standard normal draws, compiled: the same stream.

`numpy.random.default_rng` is a `Generator` over `PCG64`: a 128-bit linear congruential
state, advanced by `state = state * MULTIPLIER + inc (mod 2**128)` and then output through
XSL-RR (the xor of its halves rotated by its top 6 bits). `Generator.standard_normal` turns
the 64-bit outputs into normal doubles by the 256-layer ziggurat (its tables are numba's
copies of numpy's, `numba.np.random._constants`). `standard_normals` repeats both, so the
kernels draw a simulated episode's sensor noise themselves, from the state of that episode's
generator, and the draws are numpy's bit for bit (`tests/test_pcg64.py` checks millions, and
that the state ends where numpy's does). numba's own `Generator` support gives the same
values through a call per 64-bit output, about twice numpy's time; this runs in about half of it.

The state of one generator is a row of 4 uint64: the state's high and low words, then the
increment's (`pcg_state`, `set_pcg_state` move it between a `Generator` and such a row).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import int64, njit, types, uint64
from numba.extending import intrinsic
from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r

MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645
"""PCG64's 128-bit LCG multiplier (numpy's `PCG64`)."""
_M_HI, _M_LO = np.uint64(MULTIPLIER >> 64), np.uint64(MULTIPLIER & (2**64 - 1))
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


def set_pcg_state(generator: np.random.Generator, row: np.ndarray) -> None:
    """Put the PCG64 state `row` [4] uint64 into `generator` (its buffered 32-bit draw is kept)."""
    full = generator.bit_generator.state
    hi, lo, inc_hi, inc_lo = (int(v) for v in row)
    full["state"] = {"state": (hi << 64) | lo, "inc": (inc_hi << 64) | inc_lo}
    generator.bit_generator.state = full


@intrinsic
def _mulhi(typingctx, a, b):
    """The high 64 bits of the 128-bit product of two uint64 (one multiply instruction)."""
    sig = types.uint64(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        wide = ir.IntType(128)
        product = builder.mul(builder.zext(args[0], wide), builder.zext(args[1], wide))
        return builder.trunc(builder.lshr(product, ir.Constant(wide, 64)), ir.IntType(64))

    return sig, codegen


@njit
def _advance(hi, lo, inc_hi, inc_lo):
    """One PCG64 step: the new state (hi, lo) and its XSL-RR output (uint64)."""
    new_lo = lo * _M_LO
    new_hi = hi * _M_LO + lo * _M_HI + _mulhi(lo, _M_LO)
    lo2 = new_lo + inc_lo
    hi2 = new_hi + inc_hi + (uint64(1) if lo2 < new_lo else uint64(0))
    x = hi2 ^ lo2
    r = hi2 >> uint64(58)
    return hi2, lo2, (x >> r) | (x << ((uint64(64) - r) & uint64(63)))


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
