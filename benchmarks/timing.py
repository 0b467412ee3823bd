"""Timing helpers shared by the benchmark cases."""

import statistics
import time

__all__ = ["median_time", "interleaved_times"]


def median_time(fn, repeat):
    """Run ``fn`` ``repeat`` times; return (median seconds, all times, last result)."""
    times, out = [], None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, out


def interleaved_times(fns, repeat):
    """Run each of ``fns`` (name → callable) once per round, ``repeat`` rounds.

    Interleaving puts a fast path and its baseline under the same machine load (a shared,
    busy machine drifts over minutes); compare the best (least disturbed) runs.  Returns
    ``{name: (best seconds, all times, last result)}``.
    """
    times = {k: [] for k in fns}
    out = {}
    for _ in range(max(1, repeat)):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            out[k] = fn()
            times[k].append(time.perf_counter() - t0)
    return {k: (min(v), v, out[k]) for k, v in times.items()}
