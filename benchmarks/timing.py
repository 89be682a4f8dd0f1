"""Wall-clock timing shared by the benchmark files."""

import time

import numpy as np


def timed(benchmark, fn, rounds):
    """min and mean wall time of `fn` over `rounds` calls (also under --benchmark-disable)."""
    times = []

    def run():
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
        return out

    benchmark.pedantic(run, rounds=rounds, iterations=1, warmup_rounds=0)
    return min(times), float(np.mean(times))
