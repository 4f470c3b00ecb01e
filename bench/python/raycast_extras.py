"""raycast's own figures beside the comparison: the Python side's share of a cast_rays
call, and the peak memory of a 10M-ray call against its inputs and outputs."""

import statistics
import time

import numpy as np
import raycast

import memory
import raysets
import timing
from backends.base import THREADS


def _paired_difference(first, second, rounds):
    """Median of (time of first - time of second) over back-to-back pairs (the order
    alternating), so that the machine's drifts cancel within each pair."""
    gaps = []
    for k in range(rounds):
        times = {}
        for name, call in ((("first", first), ("second", second)) if k % 2 == 0 else
                           (("second", second), ("first", first))):
            start = time.perf_counter()
            call()
            times[name] = time.perf_counter() - start
        gaps.append(times["first"] - times["second"])
    return statistics.median(gaps)


def python_overhead(vertices, faces, rays, rounds):
    """For each ray set (kind -> (origins, directions)), side by side: the whole
    Scene.cast_rays call; the call into the extension module alone
    (raycast._core.Scene.cast_rays on the very (n, 3) / (n,) float64 views the Python
    layer hands it: broadcast origins and t ranges keep their zero strides, which the
    core reads as one origin and one range), whose difference is the Python layer's cost (also as a median of paired
    differences); and the whole call on an empty scene, where the C++ query has nothing
    to traverse, so that its time bounds everything but the traversal (Python layer,
    binding, argument checks, output allocation) from above."""
    scene = raycast.Scene()
    scene.add_mesh(vertices, faces)
    empty = raycast.Scene()
    figures = {}
    for kind, (origins, directions) in rays.items():
        count = len(directions)
        _, rows, direction_rows, low, high = raycast._scene._ray_arguments(origins, directions, 0.0, np.inf)
        whole = lambda: scene.cast_rays(origins, directions, threads=THREADS)  # noqa: E731
        extension = lambda: scene._core.cast_rays(rows, direction_rows, low, high, THREADS)  # noqa: E731
        calls = {"whole call": whole, "extension call": extension,
                 "whole call, empty scene": lambda: empty.cast_rays(origins, directions, threads=THREADS)}
        medians, samples = timing.interleaved_medians(calls, rounds)
        gap = _paired_difference(whole, extension, rounds)
        figures[kind] = {"rays": count, "medians_s": medians, "samples_s": samples, "paired_gap_s": gap,
                         "python_layer_share": gap / medians["extension call"],
                         "empty_scene_share": medians["whole call, empty scene"] / medians["whole call"]}
    return figures


def overhead_rays(arrays, count, seed=2):
    """The overhead figure's ray sets: the first `count` viewing rays of the camera
    (one eye) and `count` new random rays."""
    random = raysets.random_rays(arrays["vertices"], count, np.random.default_rng(seed))
    camera = (arrays["eye"], np.ascontiguousarray(arrays["camera_directions"].reshape(-1, 3)[:count]))
    return {"camera": camera, "random": random}


def memory_10m(vertices, faces, count, seed=3):
    """In the calling (fresh) process: the peak resident memory of one cast_rays call on
    `count` C-contiguous float64 rays (origins and directions both (count, 3)), against
    its inputs plus its outputs. The scene is built and the rays are made before the
    peak is reset, so the figure is the call's own: inputs (already resident) plus what
    the call adds."""
    scene = raycast.Scene()
    scene.add_mesh(vertices, faces)
    scene.cast_rays(np.zeros(3), np.array([[0.0, 0.0, 1.0]]), threads=THREADS)
    origins, directions = raysets.random_rays(vertices, count, np.random.default_rng(seed))
    inputs = origins.nbytes + directions.nbytes
    memory.reset_peak()
    before = memory.resident_bytes()
    hits = scene.cast_rays(origins, directions, threads=THREADS)
    added = memory.peak_bytes() - before
    outputs = sum(getattr(hits, field).nbytes for field in ("t", "object", "primitive", "uv", "normal"))
    return {"rays": count, "inputs_bytes": inputs, "outputs_bytes": outputs, "added_bytes": added,
            "peak_over_inputs_plus_outputs": (inputs + added) / (inputs + outputs)}
