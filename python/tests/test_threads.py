"""4 Python threads at once give the same results as sequential calls."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np

import spectralmark as sm
from conftest import FAST


def test_four_threads_match_sequential(spot):
    v, f = spot
    jobs = [(f"key {i}".encode(), "%04x" % (0x1234 * (i + 1) & 0xFFFF)) for i in range(4)]

    def run(job):
        key, payload = job
        out = sm.embed(v, f, key, payload, **FAST)
        d = sm.detect(out, f, key, bits=16, **FAST)
        return out, d

    sequential = [run(j) for j in jobs]
    with ThreadPoolExecutor(max_workers=4) as pool:
        parallel = list(pool.map(run, jobs))
    for (key, payload), (o1, d1), (o2, d2) in zip(jobs, sequential, parallel):
        assert np.array_equal(o1, o2)  # bit-identical
        assert np.array_equal(d1.bits, d2.bits) and np.array_equal(d1.ratios, d2.ratios)
        assert d1.bit_errors(payload) == 0
