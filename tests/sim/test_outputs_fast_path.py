"""The compiled trajectory rows give exactly the bytes of the %-format.

trajectory.csv rows (`rundir.csv_rows`) must be the bytes of `"%.4f,%d,..." % row` (the
writer falls back to it for values the formatter does not take), and the compiled CSV
reader the values of loadtxt: a run's files must not depend on which path wrote them.
(The metrics have one implementation, `core.metrics`: tests/core/test_metrics.py.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from visswarm_fly.rundir.csv_rows import ROW_BYTES, format_trajectory_rows, parse_rows
from visswarm_fly.rundir.writer import _TRAJECTORY_ROW

# Rounding edge cases of %.4f: exact binary ties (1/32 -> 312.5e-4), near-ties, signed
# zeros, values that round to zero from below, subnormals, large magnitudes.
_EDGES = np.array([
    0.0, -0.0, 0.03125, 0.09375, 0.00005, 0.00015, 2.5e-5, 7.5e-5, 1.25e-4, 0.99995, 9.99995,
    1.00005, 4.99999999e-5, 5.00000001e-5, 1e-300, 5e-324, 2.0**-15, 3 * 2.0**-17, 0.5, 1.5,
    123456789.12345, 99999999999999.0, 1e13 + 0.5,
])


def _reference_rows(t: float, ids: np.ndarray, p: np.ndarray, v: np.ndarray) -> bytes:
    rows = (
        _TRAJECTORY_ROW % (t, i, *a, *b)
        for i, a, b in zip(ids.tolist(), p.tolist(), v.tolist(), strict=True)
    )
    return "".join(rows).encode("ascii")


@pytest.mark.parametrize("kind", ["random", "edges", "binary_ties", "decimal_ties"])
def test_trajectory_rows_are_the_bytes_of_the_percent_format(kind: str) -> None:
    rng = np.random.default_rng(["random", "edges", "binary_ties", "decimal_ties"].index(kind))
    out = np.zeros(ROW_BYTES * 64, dtype=np.uint8)
    for _ in range(300):
        n = int(rng.integers(1, 64))
        if kind == "random":
            p = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-6, 6)
        elif kind == "edges":
            p = rng.choice(_EDGES, size=(n, 3)) * rng.choice([1.0, -1.0], size=(n, 3))
        elif kind == "binary_ties":
            p = rng.integers(-(10**6), 10**6, size=(n, 3)) / 2.0 ** rng.integers(0, 30, (n, 3))
        else:  # x·10^4 within an ulp of a half
            p = (rng.integers(-(10**8), 10**8, size=(n, 3)) + 0.5) / 1e4
            step = rng.choice([-np.inf, np.inf], size=(n, 3))
            p = np.where(rng.random((n, 3)) < 0.66, np.nextafter(p, step), p)
        v = rng.normal(size=(n, 3))
        ids = rng.integers(0, 10**6, size=n)
        t = float(rng.integers(0, 10**6)) / 30.0
        length = format_trajectory_rows(t, ids, np.ascontiguousarray(p), v, out)
        assert bytes(out[:length]) == _reference_rows(t, ids, p, v)


def test_values_the_formatter_does_not_take_are_refused() -> None:
    out = np.zeros(ROW_BYTES, dtype=np.uint8)
    ids = np.array([1])
    for bad in (np.nan, np.inf, -np.inf, 1e15):
        p = np.array([[0.0, bad, 0.0]])
        assert format_trajectory_rows(0.0, ids, p, np.zeros((1, 3)), out) == -1


def test_csv_reader_gives_loadtxt_values_or_declines(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    p = rng.normal(size=(50, 3)) * 100.0
    out = np.zeros(ROW_BYTES * 50, dtype=np.uint8)
    length = format_trajectory_rows(1.0 / 3.0, np.arange(1, 51), p, -p, out)
    path = tmp_path / "trajectory.csv"
    path.write_bytes(b"t,id,x,y,z,vx,vy,vz\n" + bytes(out[:length]))
    fast = parse_rows(path.read_bytes(), 8)
    assert fast is not None
    np.testing.assert_array_equal(fast, np.loadtxt(path, delimiter=",", skiprows=1))
    with_nan = parse_rows(b"t,a\n0.5000,nan\n", 2)
    assert with_nan is not None and with_nan[0, 0] == 0.5 and np.isnan(with_nan[0, 1])
    for text in (b"t,a\n1.5,inf\n", b"t,a\n1e3,1\n", b"t,a\n1.5\n", b"t,a\n1,2,3\n", b"t,a\n,1\n"):
        assert parse_rows(text, 2) is None
