"""numpy's PCG64 generator as a row of ``uint64``: many runs' generators in one array.

A batch of environments (:mod:`patrol_cli.env.vector`) steps B runs in one
compiled call. Handing numba B ``numpy.random.Generator`` objects costs
microseconds of unboxing each per call, so the batch keeps every generator's
state in one ``uint64[B, STATE]`` array instead and advances it here, draw for
draw as numpy does (``numpy/random/src/pcg64``, the default ``PCG64``, XSL-RR
128/64):

* ``random()`` -- ``(next64 >> 11) * 2**-53``;
* ``next_uint32`` -- half of a 64-bit draw, the other half kept for the next
  call (``has_uint32`` / ``uinteger`` of the bit generator's state);
* ``permutation(n)`` -- ``Generator.shuffle``'s Fisher-Yates with
  ``random_interval`` (masked rejection on 32-bit draws below ``2**32``).

:func:`to_row` / :func:`to_generator` convert from and to a real generator, so a
run can move between numpy and the batch at any draw (tested draw for draw
against numpy). :func:`uniform` is the one draw the stepping code calls: on a
``Generator`` it is ``rng.random()``, on a state row the emulation.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic, overload

#: A row: state (high, low 64 bits), increment (high, low), has_uint32, uinteger.
STATE = 6
_MULT_HI = np.uint64(2549297995355413924)  # PCG_DEFAULT_MULTIPLIER_128 >> 64
_MULT_LO = np.uint64(4865540595714422341)  # PCG_DEFAULT_MULTIPLIER_128 & (2**64 - 1)
_M32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S11 = np.uint64(11)
_S58 = np.uint64(58)
_S63 = np.uint64(63)
_ONE = np.uint64(1)
_ZERO = np.uint64(0)
_2_53 = 1.0 / 9007199254740992.0
_MASK64 = (1 << 64) - 1


def to_row(rng: np.random.Generator, row: np.ndarray) -> None:
    """Copy a PCG64 generator's state into ``row`` (``uint64[STATE]``)."""
    state = rng.bit_generator.state
    if state["bit_generator"] != "PCG64":
        raise TypeError(f"a PCG64 generator is needed, not {state['bit_generator']}")
    s, inc = state["state"]["state"], state["state"]["inc"]
    row[:] = [
        s >> 64,
        s & _MASK64,
        inc >> 64,
        inc & _MASK64,
        state["has_uint32"],
        state["uinteger"],
    ]


def to_generator(row: np.ndarray) -> np.random.Generator:
    """A new ``numpy.random.Generator`` in the state of ``row``."""
    rng = np.random.Generator(np.random.PCG64())
    set_generator(rng, row)
    return rng


def set_generator(rng: np.random.Generator, row: np.ndarray) -> None:
    """Put the PCG64 generator ``rng`` in the state of ``row``."""
    r = [int(x) for x in row]
    rng.bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": (r[0] << 64) | r[1], "inc": (r[2] << 64) | r[3]},
        "has_uint32": r[4],
        "uinteger": r[5],
    }


@intrinsic
def _mul64(typingctx, a, b):
    """The 128-bit product of two uint64 as (high, low): one ``mul`` instruction on x86-64.

    LLVM's ``i128`` product; written from 32-bit halves it took four multiplies and
    the carries (measured: a draw 4.5 ns that way, 2.1 ns this way).
    """
    if not (a == types.uint64 and b == types.uint64):
        return None
    sig = types.UniTuple(types.uint64, 2)(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        i64, i128 = ir.IntType(64), ir.IntType(128)
        product = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        hi = builder.trunc(builder.lshr(product, ir.Constant(i128, 64)), i64)
        lo = builder.trunc(product, i64)
        return context.make_tuple(builder, signature.return_type, [hi, lo])

    return sig, codegen


@njit(cache=True)
def next64(row):
    """Advance the state (``state * MULT + inc`` mod 2**128) and return XSL-RR of the new one."""
    hi, lo = _mul64(row[1], _MULT_LO)
    hi += row[0] * _MULT_LO + row[1] * _MULT_HI
    lo2 = lo + row[3]
    carry = _ONE if lo2 < lo else _ZERO
    hi = hi + row[2] + carry
    row[0] = hi
    row[1] = lo2
    rot = hi >> _S58
    x = hi ^ lo2
    return (x >> rot) | (x << ((_ZERO - rot) & _S63))


@njit(cache=True)
def random(row):
    """``Generator.random()``: a double in [0, 1)."""
    return np.float64(next64(row) >> _S11) * _2_53


@njit(cache=True)
def next_uint32(row):
    """The bit generator's ``next_uint32``: the low half now, the high half next time."""
    if row[4] != 0:
        row[4] = 0
        return row[5]
    x = next64(row)
    row[4] = 1
    row[5] = x >> _S32
    return x & _M32


@njit(cache=True)
def interval(row, hi):
    """The bit generator's ``random_interval(hi)``: uniform in ``[0, hi]`` by masked rejection."""
    if hi == 0:
        return 0
    mask = np.uint64(hi)
    mask |= mask >> np.uint64(1)
    mask |= mask >> np.uint64(2)
    mask |= mask >> np.uint64(4)
    mask |= mask >> np.uint64(8)
    mask |= mask >> np.uint64(16)
    mask |= mask >> _S32
    if hi <= 0xFFFFFFFF:
        value = next_uint32(row) & mask
        while value > np.uint64(hi):
            value = next_uint32(row) & mask
    else:
        value = next64(row) & mask
        while value > np.uint64(hi):
            value = next64(row) & mask
    return np.int64(value)


@njit(cache=True)
def permutation(row, n):
    """``Generator.permutation(n)``: ``arange(n)`` shuffled from the last position down."""
    out = np.arange(n)
    for i in range(n - 1, 0, -1):
        j = interval(row, i)
        tmp = out[i]
        out[i] = out[j]
        out[j] = tmp
    return out


# -- the plain-Python twins, on exact integers ----------------------------------


def next64_py(row: np.ndarray) -> int:
    """Twin of :func:`next64`."""
    mult = (int(_MULT_HI) << 64) | int(_MULT_LO)
    s = ((int(row[0]) << 64) | int(row[1])) * mult + ((int(row[2]) << 64) | int(row[3]))
    s &= (1 << 128) - 1
    row[0], row[1] = s >> 64, s & _MASK64
    hi = s >> 64
    x, rot = hi ^ (s & _MASK64), hi >> 58
    return ((x >> rot) | (x << ((-rot) & 63))) & _MASK64


def random_py(row: np.ndarray) -> float:
    """Twin of :func:`random`."""
    return (next64_py(row) >> 11) * _2_53


def next_uint32_py(row: np.ndarray) -> int:
    """Twin of :func:`next_uint32`."""
    if row[4]:
        row[4] = 0
        return int(row[5])
    x = next64_py(row)
    row[4], row[5] = 1, x >> 32
    return x & 0xFFFFFFFF


def permutation_py(row: np.ndarray, n: int) -> np.ndarray:
    """Twin of :func:`permutation`."""
    out = list(range(n))
    for i in range(n - 1, 0, -1):
        mask = (1 << i.bit_length()) - 1
        draw = next_uint32_py if i <= 0xFFFFFFFF else next64_py
        j = draw(row) & mask
        while j > i:
            j = draw(row) & mask
        out[i], out[j] = out[j], out[i]
    return np.array(out, np.int64)


def uniform(rng) -> float:
    """One ``random()`` draw from a ``Generator`` or from a state row (plain Python)."""
    if isinstance(rng, np.random.Generator):
        return rng.random()
    return random_py(rng)


@overload(uniform, jit_options={"cache": True})
def _uniform(rng):
    if isinstance(rng, types.NumPyRandomGeneratorType):
        return lambda rng: rng.random()
    if isinstance(rng, types.Array):
        return lambda rng: random(rng)
    return None


@njit(cache=True, inline="always")
def randint(rng, k):
    """Uniform integer in ``[0, k)`` from one draw, as :func:`patrol_cli.sim.kernel.randint`."""
    j = np.int64(uniform(rng) * k)
    return j if j < k else k - 1
