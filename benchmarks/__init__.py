"""Benchmarks: ``python -m benchmarks [NAME ...]`` runs ``benchmarks/bench_NAME.py``
(all of them without arguments). Each prints a table and compares against a baseline
measured in the same run, since these machines are noisy."""

import time


def best_of_s(fn, repeats: int) -> float:
    """The shortest wall time of ``repeats`` calls of ``fn`` (s): the least disturbed by the
    machine's other work."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)
