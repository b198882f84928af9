#!/usr/bin/python3
"""SciPy's linear_sum_assignment on a cost-matrix file: the reference for
tests/test_assignment.cpp and bench/run_assignment_bench.sh (Debian's python3-scipy,
installed by tools/setup.sh).

Usage: scipy_assignment.py IN OUT [--repeat K]

IN:  b"SPWLAP1\\0", uint64 rows, uint64 cols, rows*cols float64 (little-endian, row-major).
OUT: b"SPWLAR1\\0", uint64 rows, float64 optimal cost, float64 median seconds of K solves
     (time.perf_counter around linear_sum_assignment only, file reading excluded; K = 1
     by default), then rows int64: each row's column (-1 for an unassigned row, rows > cols).
"""
import statistics
import struct
import sys
import time

import numpy as np
from scipy.optimize import linear_sum_assignment


def main(argv):
    if len(argv) not in (3, 5) or (len(argv) == 5 and argv[3] != "--repeat"):
        sys.exit(__doc__)
    repeat = int(argv[4]) if len(argv) == 5 else 1
    with open(argv[1], "rb") as f:
        if f.read(8) != b"SPWLAP1\0":
            sys.exit(argv[1] + ": not a matrix file")
        rows, cols = struct.unpack("<QQ", f.read(16))
        cost = np.fromfile(f, dtype="<f8", count=rows * cols)
    if cost.size != rows * cols:
        sys.exit(argv[1] + ": truncated")
    cost = cost.reshape(rows, cols)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r, c = linear_sum_assignment(cost)
        times.append(time.perf_counter() - t0)
    row_to_col = np.full(rows, -1, dtype="<i8")
    row_to_col[r] = c
    total = float(cost[r, c].sum())
    with open(argv[2], "wb") as f:
        f.write(b"SPWLAR1\0")
        f.write(struct.pack("<Qdd", rows, total, statistics.median(times)))
        f.write(row_to_col.tobytes())


if __name__ == "__main__":
    main(sys.argv)
