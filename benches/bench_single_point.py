"""The single-point PML call (``model([x, y, z])`` of Python floats) in ns: the fastest and the median
of 7 rounds of 200,000 calls on a 13 x 13 x 13 table. Run it under two builds alternately to compare them.

    python benches/bench_single_point.py
"""

import time

import numpy as np

import pmlrs

m = pmlrs.PmlModel([np.linspace(0, 1, 13)] * 3, np.random.default_rng(0).random((13, 13, 13)))
p = [0.3, 0.4, 0.5]
rounds = []
for _ in range(7):
    start = time.perf_counter()
    for _ in range(200_000):
        m(p)
    rounds.append((time.perf_counter() - start) / 200_000 * 1e9)
print(f"single-point call: min {min(rounds):.0f} ns, median {np.median(rounds):.0f} ns")
