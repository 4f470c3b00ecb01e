"""raycast's own figures beside the comparison: the Python side's share of a cast_rays
call, and the peak memory of a 10M-ray call against its inputs and outputs."""

import numpy as np
import raycast

import memory
import raysets
import timing
from backends.base import THREADS


def python_overhead(vertices, faces, count, rounds, seed=2):
    """Times, side by side on the same `count` random rays: the whole
    Scene.cast_rays call; the call into the extension module alone
    (raycast._core.Scene.cast_rays, on the (n, 3) / (n,) float64 arrays the Python layer
    hands it); and the whole call on an empty scene, where the C++ query has nothing to
    traverse, so that its time bounds the binding's fixed per-ray costs (argument
    checks, output allocation) from above."""
    scene = raycast.Scene()
    scene.add_mesh(vertices, faces)
    empty = raycast.Scene()
    origins, directions = raysets.random_rays(vertices, count, np.random.default_rng(seed))
    low, high = np.zeros(count), np.full(count, np.inf)
    calls = {
        "whole call": lambda: scene.cast_rays(origins, directions, threads=THREADS),
        "extension call": lambda: scene._core.cast_rays(origins, directions, low, high, THREADS),
        "whole call, empty scene": lambda: empty.cast_rays(origins, directions, threads=THREADS),
    }
    medians, samples = timing.interleaved_medians(calls, rounds)
    whole = medians["whole call"]
    return {"rays": count, "medians_s": medians, "samples_s": samples,
            "python_layer_share": (whole - medians["extension call"]) / medians["extension call"],
            "empty_scene_share": medians["whole call, empty scene"] / whole}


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
