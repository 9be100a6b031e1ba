"""The batched rows' sensor-noise streams: NumPy's ``Generator.standard_normal``, drawn two at a time in compiled code.

The single env reads its sensor noise from blocks of ``NOISE_BLOCK`` standard normals of its generator: the
first reading of an episode draws a block, a used-up block draws the next, and the next episode (a reset
without a seed) continues the generator after the last whole block (:mod:`edgefollow.envs.edge_env`).
NumPy's normals do not depend on how the stream is cut into blocks, so a row of the batched backend
(:class:`NoiseStreams`) need not hold its block: it reads its generator's next two normals at each reading,
and at the episode's end skips what is left of the block, so the generator ends where the single env's
does. Its reads and skips are compiled kernels that draw what NumPy draws:

- the bit generator is NumPy's PCG64 (XSL-RR 128/64: ``pcg64_next64`` of numpy/random/src/pcg64/pcg64.h,
  a 128-bit LCG step, then the output of the new state), taken from the row's ``bit_generator.state``
  when its episode starts (after the reset's own draws) and written back to it when the episode ends;
- a normal is NumPy's ziggurat, ``random_standard_normal`` of numpy/random/src/distributions/distributions.c,
  on its tables (numba's copy of NumPy's ``ziggurat_constants.h``, which numba compiles into its own
  ``Generator.standard_normal``), a double being ``(raw >> 11) * 2**-53`` as in ``pcg64_next_double``.

So every value, and every generator's state after an episode, is NumPy's bit for bit (``tests/test_noise.py``
draws millions, tails and wedges included; ``tests/test_vector.py`` compares rows with single envs). A
batch neither stores its blocks (32 KB per row) nor gathers from them, and skipping a block's unread rest
costs a fraction of drawing it (docs/performance.md#the-batched-sensor-noise-streams).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, TypeAlias, cast

import numba
import numpy as np
from edgefollow.envs.jit import njit, njit_parallel
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic
from numba.np.random import _constants as ziggurat  # NumPy's tables (ziggurat_constants.h), as numba ships them

KI = np.asarray(ziggurat.ki_double, dtype=np.uint64)
WI = np.asarray(ziggurat.wi_double, dtype=np.float64)
FI = np.asarray(ziggurat.fi_double, dtype=np.float64)
NOR_R = float(ziggurat.ziggurat_nor_r)  # where the tail starts
NOR_INV_R = float(ziggurat.ziggurat_nor_inv_r)
#: PCG's default 128-bit multiplier (PCG_DEFAULT_MULTIPLIER_HIGH, _LOW), as two 64-bit words.
MULTIPLIER_HI, MULTIPLIER_LO = np.uint64(2549297995355413924), np.uint64(4865540595714422341)
#: x * SIGNS[bit] is x or exactly -x (a branch on the random sign bit mispredicts half the time).
SIGNS = np.array([1.0, -1.0])
_MASK64 = (1 << 64) - 1
_U = np.uint64
U64: TypeAlias = np.uint64  # a PCG64 word
_ZERO, _LOW_BYTE, _MANTISSA = _U(0), _U(0xFF), _U(0x000FFFFFFFFFFFFF)
_ONE, _EIGHT, _NINE, _ELEVEN, _FIFTY_EIGHT, _SIXTY_THREE = map(_U, (1, 8, 9, 11, 58, 63))
_TO_DOUBLE = 1.0 / 9007199254740992.0  # 2**-53
#: A row's PCG64 state as four 64-bit words.
HI, LO, INC_HI, INC_LO = range(4)


class NoiseStreams:
    """``n`` rows' noise streams, read two normals per sensor reading, in blocks of ``block`` (even) normals.

    A row's stream is *live* from :meth:`start`, which loads its generator's state into :attr:`words`, to
    :meth:`end`, which gives it back; meanwhile its generator object lags behind and must not be drawn from.
    (A quick auto-reset, :mod:`edgefollow.envs.quick_reset`, ends and restarts a live stream in compiled
    code, drawing the row's contour from :attr:`words`: the generator then lags until the row's next
    :meth:`end`.)
    """

    ROW_ARRAYS = ("words", "left", "live")

    def __init__(self, n: int, block: int) -> None:
        if block <= 0 or block % 2:
            raise ValueError(f"block: expected a positive even number of normals, got {block!r}")
        self.block = block
        self.words = np.zeros((n, 4), dtype=np.uint64)  # per row: its PCG64 state (HI, LO, INC_HI, INC_LO)
        self.left = np.zeros(n, dtype=np.int64)  # per row: the normals left in its block (0: none drawn yet)
        self.live = np.zeros(n, dtype=bool)
        self._states: list[dict[str, Any] | None] = [None] * n  # per live row: its generator's state dict

    def start(self, rows: np.ndarray, generators: Sequence[np.random.Generator | None]) -> None:
        """Start the streams of ``rows`` (not live) where their generators are: no block drawn yet."""
        for i in rows.tolist():
            generator = generators[i]
            if generator is None or type(generator.bit_generator) is not np.random.PCG64:
                name = "None" if generator is None else type(generator.bit_generator).__name__
                raise TypeError(
                    f"generators[{i}]: expected a numpy Generator on PCG64 (seeding.np_random's), got {name}"
                )
            state = cast(dict[str, Any], generator.bit_generator.state)  # a new dict at each read
            s, inc = state["state"]["state"], state["state"]["inc"]
            self.words[i] = (s >> 64, s & _MASK64, inc >> 64, inc & _MASK64)
            self._states[i] = state
        self.left[rows], self.live[rows] = 0, True

    def read(self, rows: np.ndarray, out: np.ndarray) -> None:
        """``out[r]`` = the next two normals of the live row ``rows[r]`` (a used-up block starts the next one)."""
        normal_pairs(self.words, self.left, self.block, rows, out)

    def end(
        self,
        rows: np.ndarray,
        generators: Sequence[np.random.Generator | None],
        continued: bool,
        parallel: bool = False,
    ) -> None:
        """End the streams of ``rows``.

        If their generators are ``continued`` (a reset without a seed), a live row skips the rest of its block
        and gives its generator its state back; else the streams are dropped. ``parallel``: skip in numba's
        parallel loop (many rows), else in one thread (an auto-reset's few rows: a launch costs more).
        """
        live = rows[self.live[rows]]
        if continued and len(live):
            (skip_normals if parallel else skip_normals_serial)(self.words, self.left, live)
            for i, (hi, lo, _, _) in zip(live.tolist(), self.words[live].tolist(), strict=True):
                state, generator = self._states[i], generators[i]
                assert state is not None and generator is not None  # set by start
                state["state"]["state"] = (hi << 64) | lo
                generator.bit_generator.state = state
        for i in live.tolist():
            self._states[i] = None
        self.left[rows], self.live[rows] = 0, False

    def keep(self, rows: np.ndarray) -> None:
        """Keep only ``rows`` (in that order)."""
        for name in self.ROW_ARRAYS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[rows]))
        self._states = [self._states[i] for i in rows]


@njit
def normal_pairs(words: np.ndarray, left: np.ndarray, block: int, rows: np.ndarray, out: np.ndarray) -> None:
    """``out[r]`` = the next two standard normals of the PCG64 state ``words[rows[r]]`` (advanced past them).

    ``left[rows[r]]``, the normals left in the row's block, counts them (a used-up block starts the next).
    A first pass draws the pairs whose two draws fall in the ziggurat's rectangles (~98 %); the rows with a
    draw outside them are drawn again, from their unchanged states, by :func:`standard_normal` in a second
    pass (a loop without the slow paths compiles to far faster code).
    """
    again = np.empty(len(rows), dtype=np.int64)
    count = 0
    for r in range(len(rows)):
        i = rows[r]
        w = words[i]
        hi, lo, inc_hi, inc_lo = w[HI], w[LO], w[INC_HI], w[INC_LO]
        hi, lo, inside_a, a = _rectangle_normal(hi, lo, inc_hi, inc_lo)
        hi, lo, inside_b, b = _rectangle_normal(hi, lo, inc_hi, inc_lo)
        if inside_a and inside_b:
            out[r, 0], out[r, 1] = a, b
            w[HI], w[LO] = hi, lo
        else:
            again[count] = r
            count += 1
        left[i] = (left[i] if left[i] > 0 else block) - 2
    for k in range(count):
        r = again[k]
        w = words[rows[r]]
        hi, lo, inc_hi, inc_lo = w[HI], w[LO], w[INC_HI], w[INC_LO]
        hi, lo, out[r, 0] = standard_normal(hi, lo, inc_hi, inc_lo)
        hi, lo, out[r, 1] = standard_normal(hi, lo, inc_hi, inc_lo)
        w[HI], w[LO] = hi, lo


@njit
def _rectangle_normal(hi: U64, lo: U64, inc_hi: U64, inc_lo: U64) -> tuple[U64, U64, bool, float]:
    """:func:`standard_normal`'s first draw: (hi, lo, whether it fell in a rectangle, its value if it did)."""
    hi, lo, r = next_raw(hi, lo, inc_hi, inc_lo)
    idx = r & _LOW_BYTE
    rabs = (r >> _NINE) & _MANTISSA
    return hi, lo, rabs < KI[idx], float(rabs) * WI[idx] * SIGNS[(r >> _EIGHT) & _ONE]


@njit_parallel
def skip_normals(words: np.ndarray, left: np.ndarray, rows: np.ndarray) -> None:
    """Advance the PCG64 states ``words[rows[r]]`` past the ``left[rows[r]]`` normals left in their blocks."""
    for r in numba.prange(len(rows)):
        skip_row(words[rows[r]], left[rows[r]])


@njit
def skip_normals_serial(words: np.ndarray, left: np.ndarray, rows: np.ndarray) -> None:
    """:func:`skip_normals` in one thread, for the few rows of an auto-reset (a parallel launch costs more)."""
    for r in range(len(rows)):
        skip_row(words[rows[r]], left[rows[r]])


@njit
def skip_row(w: np.ndarray, count: int) -> None:
    """Advance the PCG64 state ``w`` (HI, LO, INC_HI, INC_LO) past ``count`` standard normals."""
    hi, lo, inc_hi, inc_lo = w[HI], w[LO], w[INC_HI], w[INC_LO]
    for _ in range(count):
        hi, lo = skip_normal(hi, lo, inc_hi, inc_lo)
    w[HI], w[LO] = hi, lo


@intrinsic
def _mul_high(typingctx: Any, a: Any, b: Any) -> Any:
    """The high 64 bits of the 128-bit product of two uint64 (LLVM's i128 multiply: one ``mul`` on x86-64)."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        wide = ir.IntType(128)
        product = builder.mul(builder.zext(args[0], wide), builder.zext(args[1], wide))
        return builder.trunc(builder.lshr(product, ir.Constant(wide, 64)), ir.IntType(64))

    return types.uint64(types.uint64, types.uint64), codegen


@njit
def next_raw(hi: U64, lo: U64, inc_hi: U64, inc_lo: U64) -> tuple[U64, U64, U64]:
    """``pcg64_next64``: (hi, lo, output) of the next state.

    The state (hi, lo) <- state * multiplier + increment (mod 2**128); the output is its XSL-RR.
    """
    high = _mul_high(lo, MULTIPLIER_LO) + hi * MULTIPLIER_LO + lo * MULTIPLIER_HI  # type: ignore[call-arg]
    low = lo * MULTIPLIER_LO
    new_lo = low + inc_lo
    new_hi = high + inc_hi + (_ONE if new_lo < low else _ZERO)
    x, rot = new_hi ^ new_lo, new_hi >> _FIFTY_EIGHT
    return new_hi, new_lo, (x >> rot) | (x << ((_U(64) - rot) & _SIXTY_THREE))


@njit
def next_double(hi: U64, lo: U64, inc_hi: U64, inc_lo: U64) -> tuple[U64, U64, float]:
    """``pcg64_next_double``: the top 53 bits of the next output, scaled to [0, 1): (hi, lo, double)."""
    hi, lo, raw = next_raw(hi, lo, inc_hi, inc_lo)
    return hi, lo, float(raw >> _ELEVEN) * _TO_DOUBLE


@njit
def standard_normal(hi: U64, lo: U64, inc_hi: U64, inc_lo: U64) -> tuple[U64, U64, float]:
    """NumPy's ``random_standard_normal`` (the ziggurat) on the PCG64 state (hi, lo): (hi, lo, normal)."""
    while True:
        hi, lo, r = next_raw(hi, lo, inc_hi, inc_lo)
        idx = r & _LOW_BYTE
        rabs = (r >> _NINE) & _MANTISSA
        x = float(rabs) * WI[idx] * SIGNS[(r >> _EIGHT) & _ONE]
        if rabs < KI[idx]:
            return hi, lo, x  # the rectangles: ~99% of the draws
        hi, lo, accepted, tail = _rejection(hi, lo, inc_hi, inc_lo, idx, x)
        if accepted:
            if idx == _ZERO:
                return hi, lo, -(NOR_R + tail) if (rabs >> _EIGHT) & _ONE == _ONE else NOR_R + tail
            return hi, lo, x


@njit
def skip_normal(hi: U64, lo: U64, inc_hi: U64, inc_lo: U64) -> tuple[U64, U64]:
    """:func:`standard_normal`'s draws without its value: the state (hi, lo) after one normal."""
    while True:
        hi, lo, r = next_raw(hi, lo, inc_hi, inc_lo)
        idx = r & _LOW_BYTE
        rabs = (r >> _NINE) & _MANTISSA
        if rabs < KI[idx]:
            return hi, lo
        hi, lo, accepted, _ = _rejection(hi, lo, inc_hi, inc_lo, idx, float(rabs) * WI[idx])
        if accepted:
            return hi, lo


@njit
def _rejection(hi: U64, lo: U64, inc_hi: U64, inc_lo: U64, idx: U64, x: float) -> tuple[U64, U64, bool, float]:
    """The ziggurat's slow paths for a draw outside the rectangles: (hi, lo, accepted, the tail's excess)."""
    if idx == _ZERO:  # the tail, by Marsaglia's method: always accepted in the end
        while True:
            hi, lo, u = next_double(hi, lo, inc_hi, inc_lo)
            xx = -NOR_INV_R * math.log1p(-u)
            hi, lo, v = next_double(hi, lo, inc_hi, inc_lo)
            yy = -math.log1p(-v)
            if yy + yy > xx * xx:
                return hi, lo, True, xx
    hi, lo, u = next_double(hi, lo, inc_hi, inc_lo)  # a wedge (x's sign does not enter)
    return hi, lo, (FI[idx - _ONE] - FI[idx]) * u + FI[idx] < math.exp(-0.5 * x * x), 0.0
