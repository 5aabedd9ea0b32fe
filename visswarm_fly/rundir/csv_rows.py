"""trajectory.csv rows of one instant, formatted by one compiled call.

`format_trajectory_rows` writes the bytes that Python's `"%.4f,%d,%.4f,...\\n" % row` gives
for every row (`t,id,x,y,z,vx,vy,vz`), byte for byte, ~10x faster than the %-format of a
whole block: the file of a run must not depend on which of the two wrote it (determinism
by seed, and files written before this existed).

`%.4f` is the correctly rounded decimal of the binary double, ties to even. A double is
m·2^e exactly (m < 2^53), so x·10^4 = (m·625)·2^(e+4) with m·625 < 2^63: the rounding is
one integer shift and a remainder test, no floating point at all. Values this cannot
take (not finite, or |x| >= 1e14, where the integer part would not fit) make the call
return -1 and the caller uses the %-format instead.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
ByteArray = npt.NDArray[np.uint8]

ROW_BYTES = 200  # bytes a row can take at most: 8 fields of <= 21 characters, commas, newline
_LIMIT = 1e14  # |x| below this: x·10^4 < 10^18 fits an int64 with room


@numba.njit(cache=True)
def _put_int(out: ByteArray, pos: int, value: int) -> int:
    """Decimal digits of `value` >= 0 at out[pos:], like `%d`; returns the next position."""
    if value == 0:
        out[pos] = 48
        return pos + 1
    digits = 0
    rest = value
    while rest > 0:
        digits += 1
        rest //= 10
    end = pos + digits
    k = end - 1
    while value > 0:
        out[k] = 48 + value % 10
        value //= 10
        k -= 1
    return end


@numba.njit(cache=True)
def _fixed4(x: float) -> int:
    """round_half_even(|x|·10^4) exactly (|x| < 1e14, finite)."""
    a = abs(x)
    if a == 0.0:
        return 0
    mantissa, exponent = math.frexp(a)  # a = mantissa·2^exponent, 0.5 <= mantissa < 1
    m = int(mantissa * 9007199254740992.0)  # ·2^53: exact, an integer < 2^53
    scaled = m * 625  # x·10^4 = scaled·2^(exponent - 53 + 4), scaled < 2^63
    shift = 49 - exponent  # = -(exponent - 53 + 4)
    if shift <= 0:
        return scaled << (-shift)  # |x| < 1e14 keeps this below 2^63
    if shift >= 64:
        return 0  # below 2^-15·10^-4: rounds to zero
    q = scaled >> shift
    r = scaled - (q << shift)
    half = 1 << (shift - 1)
    if r > half or (r == half and (q & 1) == 1):
        q += 1
    return q


@numba.njit(cache=True)
def _put_fixed4(out: ByteArray, pos: int, x: float) -> int:
    """`%.4f` of x at out[pos:]; returns the next position."""
    if math.copysign(1.0, x) < 0.0:  # Python writes "-0.0000" for -0.0 and tiny negatives
        out[pos] = 45
        pos += 1
    n = _fixed4(x)
    pos = _put_int(out, pos, n // 10000)
    out[pos] = 46
    frac = n % 10000
    out[pos + 1] = 48 + frac // 1000
    out[pos + 2] = 48 + (frac // 100) % 10
    out[pos + 3] = 48 + (frac // 10) % 10
    out[pos + 4] = 48 + frac % 10
    return pos + 5


@numba.njit(cache=True)
def _format_rows(t: float, ids: IntArray, p: FloatArray, v: FloatArray, out: ByteArray) -> int:
    n = ids.shape[0]
    if not (math.isfinite(t) and abs(t) < _LIMIT):
        return -1
    for i in range(n):
        if ids[i] < 0:
            return -1
        for k in range(3):
            if not (math.isfinite(p[i, k]) and abs(p[i, k]) < _LIMIT):
                return -1
            if not (math.isfinite(v[i, k]) and abs(v[i, k]) < _LIMIT):
                return -1
    # The time field is the same in every row: format it once, copy it.
    head = _put_fixed4(out, 0, t)
    pos = 0
    for i in range(n):
        if i > 0:
            for k in range(head):
                out[pos + k] = out[k]
        pos += head
        out[pos] = 44
        pos = _put_int(out, pos + 1, ids[i])
        for k in range(3):
            out[pos] = 44
            pos = _put_fixed4(out, pos + 1, p[i, k])
        for k in range(3):
            out[pos] = 44
            pos = _put_fixed4(out, pos + 1, v[i, k])
        out[pos] = 10
        pos += 1
    return pos


def format_trajectory_rows(
    t: float, ids: IntArray, positions: FloatArray, velocities: FloatArray, out: ByteArray
) -> int:
    """Write the rows of instant `t` (s) into `out` (>= ROW_BYTES·n bytes); return the length.

    `ids` (n,) int64 >= 0, `positions`/`velocities` (n, 3) float64 C-contiguous (m, m/s).
    -1: some value cannot be written here (not finite, too large): use the %-format.
    """
    return int(_format_rows(float(t), ids, positions, velocities, out))


@numba.njit(cache=True)
def _parse_rows(text: ByteArray, start: int, out: FloatArray) -> int:
    """Parse lines of `columns` comma-separated plain decimals from text[start:] into out.

    Returns the rows parsed, or -1 at anything else (inf, exponents, > 15 digits, a wrong
    number of fields): the caller then uses numpy's general reader.
    """
    columns = out.shape[1]
    n = text.shape[0]
    pos = start
    row = 0
    while pos < n:
        if text[pos] == 10:  # an empty line
            pos += 1
            continue
        if row >= out.shape[0]:
            return -1
        for col in range(columns):
            negative = False
            if pos < n and text[pos] == 45:
                negative = True
                pos += 1
            if pos + 2 < n and text[pos] == 110 and text[pos + 1] == 97 and text[pos + 2] == 110:
                out[row, col] = np.nan  # "nan": a metric without a pair
                pos += 3
                value = -1
            else:
                value = 0
            digits = 0
            scale = 0
            seen_point = False
            while value >= 0 and pos < n:
                c = text[pos]
                if 48 <= c <= 57:
                    value = value * 10 + (c - 48)
                    digits += 1
                    if seen_point:
                        scale += 1
                elif c == 46 and not seen_point:
                    seen_point = True
                else:
                    break
                pos += 1
            if value >= 0:
                if digits == 0 or digits > 15:
                    return -1
                # value < 10^15 < 2^53 and 10^scale are exact: the division rounds once,
                # to the double nearest the decimal, as strtod does.
                x = value / 10.0**scale if scale > 0 else float(value)
                out[row, col] = -x if negative else x
            last = col == columns - 1
            if pos < n:
                c = text[pos]
                if last:
                    if c == 13:
                        pos += 1
                        c = text[pos] if pos < n else 10
                    if c != 10:
                        return -1
                elif c != 44:
                    return -1
                pos += 1
            elif not last:
                return -1
        row += 1
    return row


def parse_rows(data: bytes, columns: int) -> FloatArray | None:
    """The rows of a CSV text (header line skipped) as (rows, columns) float64, the values
    numpy's loadtxt would give; None when the text is not plain decimals (use loadtxt)."""
    text = np.frombuffer(data, dtype=np.uint8)
    first = data.find(b"\n")
    if first < 0:
        return np.zeros((0, columns))
    out = np.empty((data.count(b"\n", first + 1) + 1, columns))
    rows = int(_parse_rows(text, first + 1, out))
    return None if rows < 0 else out[:rows]


__all__ = ["ROW_BYTES", "format_trajectory_rows", "parse_rows"]
