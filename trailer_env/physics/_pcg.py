"""numpy's ``default_rng(seed)`` for compiled code: ``SeedSequence``, ``PCG64`` and the draws.

A reset draws its road from a generator of its own, ``np.random.default_rng(road_seed)``.
Making that generator in Python costs more than the whole road (its ``SeedSequence`` hashes the
seed in Python code); these functions do the same integer arithmetic in numba, so that a
compiled reset can draw the road without leaving compiled code:

* :func:`seed_state`: ``SeedSequence(seed).generate_state(4, np.uint64)`` of an integer seed
  in ``[0, 2**64)`` (numpy's ``mix_entropy`` and ``generate_state``, pool size 4), then
  ``pcg64_set_seed``: the 128-bit state and increment of ``PCG64(seed)``;
* :func:`next64` (``pcg64_next64``: one 128-bit LCG step, XSL-RR output), :func:`next_double`
  (``Generator.random()``: ``(next64 >> 11) * 2**-53``), :func:`next_uint32` (the bit
  generator's buffered 32-bit draw) and :func:`integers01` (``Generator.integers(0, 2)``:
  Lemire's bounded draw on one 32-bit word, which for two values is its top bit).

The state is a ``uint64`` array ``[state_hi, state_lo, inc_hi, inc_lo, has_uint32, uinteger]``.
``tests/physics/test_pcg.py`` compares every function with numpy (states, draws, interleavings).
All constants are ``np.uint64`` so that numba never mixes signed and unsigned integers (which
it would promote to float).
"""

from __future__ import annotations

import numpy as np

from trailer_env.physics._jitable import jitable

_M32 = np.uint64(0xFFFFFFFF)
_S11 = np.uint64(11)
_S16 = np.uint64(16)
_S31 = np.uint64(31)
_S32 = np.uint64(32)
_S58 = np.uint64(58)
_S63 = np.uint64(63)
_ONE = np.uint64(1)
_ZERO = np.uint64(0)
# SeedSequence's hash constants (numpy/random/bit_generator.pyx)
_INIT_A = np.uint64(0x43B0D7E5)
_MULT_A = np.uint64(0x931E8875)
_INIT_B = np.uint64(0x8B51F9DD)
_MULT_B = np.uint64(0x58F38DED)
_MIX_MULT_L = np.uint64(0xCA01F9DD)
_MIX_MULT_R = np.uint64(0x4973F715)
# PCG's default 128-bit multiplier
_MUL_HI = np.uint64(2549297995355413924)
_MUL_LO = np.uint64(4865540595714422341)
_TWO_M53 = 1.0 / 9007199254740992.0

STATE_WORDS = 6  #: length of the state array


@jitable
def _mix(x, y):  # pragma: no cover - compiled by numba
    r = (_MIX_MULT_L * x - _MIX_MULT_R * y) & _M32
    return r ^ (r >> _S16)


@jitable
def _mul64(a, b):  # pragma: no cover - compiled by numba
    """The 128-bit product of two 64-bit words as ``(hi, lo)``."""
    a_lo, a_hi, b_lo, b_hi = a & _M32, a >> _S32, b & _M32, b >> _S32
    p0, p1, p2, p3 = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    mid = (p0 >> _S32) + (p1 & _M32) + (p2 & _M32)
    return p3 + (p1 >> _S32) + (p2 >> _S32) + (mid >> _S32), (p0 & _M32) | ((mid & _M32) << _S32)


@jitable
def _step(st):  # pragma: no cover - compiled by numba
    """``state = state * MULT + inc`` modulo 2**128."""
    s_hi, s_lo = st[0], st[1]
    hi, lo = _mul64(s_lo, _MUL_LO)
    hi = hi + s_lo * _MUL_HI + s_hi * _MUL_LO
    new_lo = lo + st[3]
    carry = _ONE if new_lo < lo else _ZERO
    st[0] = hi + st[2] + carry
    st[1] = new_lo


@jitable
def seed_state(seed, st):  # pragma: no cover - compiled by numba
    """``st`` := the state of ``np.random.PCG64(seed)`` (``seed``: a ``uint64``)."""
    entropy = np.zeros(4, dtype=np.uint64)
    n_words = 1
    entropy[0] = seed & _M32
    if (seed >> _S32) != _ZERO:
        entropy[1] = seed >> _S32
        n_words = 2
    pool = np.zeros(4, dtype=np.uint64)
    h = _INIT_A
    for i in range(4):  # hashmix of each word (zeros past the entropy)
        v = entropy[i] if i < n_words else _ZERO
        v = v ^ h
        h = (h * _MULT_A) & _M32
        v = (v * h) & _M32
        pool[i] = v ^ (v >> _S16)
    for i_src in range(4):
        for i_dst in range(4):
            if i_src != i_dst:
                v = pool[i_src] ^ h
                h = (h * _MULT_A) & _M32
                v = (v * h) & _M32
                pool[i_dst] = _mix(pool[i_dst], v ^ (v >> _S16))
    words = np.zeros(8, dtype=np.uint64)
    h = _INIT_B
    for i in range(8):  # generate_state(4, uint64): eight 32-bit words, little-endian pairs
        v = pool[i % 4] ^ h
        h = (h * _MULT_B) & _M32
        v = (v * h) & _M32
        words[i] = v ^ (v >> _S16)
    w0 = words[0] | (words[1] << _S32)
    w1 = words[2] | (words[3] << _S32)
    w2 = words[4] | (words[5] << _S32)
    w3 = words[6] | (words[7] << _S32)
    # pcg64_set_seed: state 0, inc = (initseq << 1) | 1, step, state += initstate, step
    st[0], st[1] = _ZERO, _ZERO
    st[2] = (w2 << _ONE) | (w3 >> _S63)
    st[3] = (w3 << _ONE) | _ONE
    _step(st)
    lo = st[1] + w1
    carry = _ONE if lo < w1 else _ZERO
    st[0] = st[0] + w0 + carry
    st[1] = lo
    _step(st)
    st[4], st[5] = _ZERO, _ZERO


@jitable
def next64(st):  # pragma: no cover - compiled by numba
    """``pcg64_next64``: step, then the XSL-RR output of the new state."""
    _step(st)
    x = st[0] ^ st[1]
    rot = st[0] >> _S58
    return (x >> rot) | (x << ((_ZERO - rot) & _S63))


@jitable
def next_double(st):  # pragma: no cover - compiled by numba
    """``Generator.random()``."""
    return float(next64(st) >> _S11) * _TWO_M53


@jitable
def next_uint32(st):  # pragma: no cover - compiled by numba
    """The bit generator's 32-bit draw: the upper half of a 64-bit draw kept for the next call."""
    if st[4] != _ZERO:
        st[4] = _ZERO
        return st[5]
    x = next64(st)
    st[4] = _ONE
    st[5] = x >> _S32
    return x & _M32


@jitable
def integers01(st):  # pragma: no cover - compiled by numba
    """``Generator.integers(0, 2)``: Lemire's ``(u32 * 2) >> 32``, the top bit (never rejected)."""
    return int(next_uint32(st) >> _S31)
