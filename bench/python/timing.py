"""Side-by-side timing: one untimed warm-up per call, then rounds in which every call
runs once (in an order that rotates round by round), so that the shared machine's drifts
fall on all libraries alike; medians per call."""

import statistics
import time


def _timed(call):
    start = time.perf_counter()
    result = call()
    return time.perf_counter() - start, result


def interleaved_medians(calls, rounds, on_warmup=None):
    """Median seconds of each of `calls` (name -> zero-argument callable) and every
    sample. `on_warmup(name, result)` sees each warm-up's result (untimed)."""
    for name, call in calls.items():
        _, result = _timed(call)
        if on_warmup is not None:
            on_warmup(name, result)
        del result
    names = list(calls)
    samples = {name: [] for name in names}
    for k in range(rounds):
        shift = k % len(names)
        for name in names[shift:] + names[:shift]:
            seconds, result = _timed(calls[name])
            del result
            samples[name].append(seconds)
    return {name: statistics.median(times) for name, times in samples.items()}, samples


def fastest_settings(backend, scene, rays, variants, rounds):
    """The variant of `backend.cast` with the lowest median on `rays`, and each
    variant's median (an empty list when there is nothing to choose)."""
    if len(variants) == 1:
        return variants[0], []
    prepared = [backend.prepare(rays, settings) for settings in variants]
    calls = {k: (lambda k=k: backend.cast(scene, prepared[k], variants[k])) for k in range(len(variants))}
    medians, _ = interleaved_medians(calls, rounds)
    best = min(medians, key=medians.get)
    return variants[best], [{"settings": variants[k], "median_s": medians[k]} for k in medians]
