"""raycast's Python package against Open3D, Mitsuba 3, embreex and trimesh: the same
rays and points, side by side in one run. Prints markdown tables and writes JSON.

A benchmark, not a test: it asserts nothing about speed. Run it with the benchmark's own
environment (bench/python/setup-env makes it), e.g. `make bench-python`.
"""

import argparse
import gc
import importlib
import json
import os
import platform
import subprocess
import sys
import time

# numpy's OpenBLAS keeps its threads spinning after numpy's own work, which takes one of
# the machine's cores from whichever library runs next; no library here needs BLAS.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)

import data  # noqa: E402
import memory  # noqa: E402
import raycast_extras  # noqa: E402
import report  # noqa: E402
import timing  # noqa: E402
from backends.base import THREADS  # noqa: E402

# Command-line name -> (module, class) in backends/.
BACKENDS = {
    "raycast": ("backends.raycast_backend", "Raycast"),
    "open3d": ("backends.open3d_backend", "Open3D"),
    "mitsuba": ("backends.mitsuba_backend", "Mitsuba"),
    "embreex": ("backends.embreex_backend", "Embreex"),
    "trimesh": ("backends.trimesh_backend", "Trimesh"),
}

# A hit's t counts as different when it is off by more than this share of the mesh's
# bounding-box diagonal (float32 libraries are off by about 1e-7 of it on the same
# triangle, so larger gaps mean another surface was hit).
T_TOLERANCE = 1e-5


def make_backend(key):
    module, cls = BACKENDS[key]
    return getattr(importlib.import_module(module), cls)()


def disagreements(peer, reference, directions, diagonal):
    """How a library's first hits differ from the reference's on the same rays."""
    (t, triangle), (t_ref, triangle_ref) = peer, reference
    hit, hit_ref = np.isfinite(t), np.isfinite(t_ref)
    both = hit & hit_ref
    gap = np.zeros(len(t))
    gap[both] = np.abs(t[both] - t_ref[both]) * np.linalg.norm(directions.reshape(-1, 3)[both], axis=1) / diagonal
    same = both & (triangle == triangle_ref)
    return {
        "hit_miss": int((hit != hit_ref).sum()),
        "triangle": int((both & (triangle != triangle_ref)).sum()),
        "t_off": int((both & (gap > T_TOLERANCE)).sum()),
        "max_t_gap_same_triangle": float(gap[same].max()) if same.any() else 0.0,
    }


def measure_mesh(name, arrays, backends, args):
    """Build times, tuned settings, speeds and disagreements for one mesh."""
    vertices, faces = arrays["vertices"], arrays["faces"]
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    result = {"triangles": int(len(faces)), "vertices": int(len(vertices)), "libraries": {},
              "ray_sets": {}, "contains": {}}
    scenes, builds = {}, {b.name: [] for b in backends}
    for _ in range(args.build_rounds):
        for b in backends:
            scenes.pop(b.name, None)
            gc.collect()
            start = time.perf_counter()
            scenes[b.name] = b.build(vertices, faces)
            builds[b.name].append(time.perf_counter() - start)
    for b in backends:
        result["libraries"][b.name] = {"build_s": float(np.median(builds[b.name])), "build_samples_s": builds[b.name]}
    reference = backends[0]
    for kind, rays in data.ray_sets(arrays).items():
        count = rays["directions"].size // 3
        chosen, tried = {}, {}
        for b in backends:
            chosen[b.name], tried[b.name] = timing.fastest_settings(
                b, scenes[b.name], rays, b.variants[kind], args.tune_rounds)
        prepared = {b.name: b.prepare(rays, chosen[b.name]) for b in backends}
        hits = {}
        by_name = {b.name: b for b in backends}
        medians, samples = timing.interleaved_medians(
            {b.name: (lambda b=b: b.cast(scenes[b.name], prepared[b.name], chosen[b.name])) for b in backends},
            args.rounds, on_warmup=lambda n, out: hits.__setitem__(n, by_name[n].hits(out, rays)))
        rows = {}
        for b in backends:
            rows[b.name] = {"median_s": medians[b.name], "samples_s": samples[b.name],
                            "mrays_per_s": count / medians[b.name] / 1e6,
                            "settings": chosen[b.name], "settings_tried": tried[b.name]}
            if b is not reference:
                rows[b.name]["vs_reference"] = disagreements(hits[b.name], hits[reference.name],
                                                             rays["directions"], diagonal)
        hit_share = float(np.isfinite(hits[reference.name][0]).mean())
        result["ray_sets"][kind] = {"rays": count, "reference": reference.name,
                                    "reference_hit_share": hit_share, "libraries": rows}
    result["contains"] = measure_contains(arrays, backends, scenes, args)
    return result


def measure_contains(arrays, backends, scenes, args):
    """Speed and error count of every inside test against the constructed truth."""
    points, inside = arrays["points"], arrays["inside"]
    rows, calls, errors = {}, {}, {}
    for b in backends:
        for settings in b.contains_variants or []:
            label = b.name + "".join(f" ({k}={v})" for k, v in settings.items())
            prepared = b.prepare_points(points, settings)
            calls[label] = (lambda b=b, p=prepared, s=settings: b.contains(scenes[b.name], p, s))
            rows[label] = {"library": b.name, "settings": settings}
    if not calls:
        return {}
    medians, samples = timing.interleaved_medians(
        calls, args.contains_rounds,
        on_warmup=lambda label, out: errors.__setitem__(label, int((np.asarray(out, bool) != inside).sum())))
    for label, row in rows.items():
        row.update({"median_s": medians[label], "samples_s": samples[label],
                    "mpoints_per_s": len(points) / medians[label] / 1e6,
                    "errors": errors[label], "error_rate": errors[label] / len(points)})
    return {"points": int(len(points)), "inside_share": float(inside.mean()), "libraries": rows}


def memory_worker(key, mesh, settings, args):
    """In a fresh process: the peak resident memory of one library's build, both ray
    sets and its first inside test, above the loaded inputs."""
    backend = make_backend(key)
    arrays = data.load(mesh, args.cache, args.shared)
    rays = data.ray_sets(arrays)
    prepared = {kind: backend.prepare(rays[kind], settings[kind]) for kind in rays}
    points = backend.prepare_points(arrays["points"], backend.contains_variants[0]) if backend.contains_variants else None
    memory.reset_peak()
    base = memory.resident_bytes()
    scene = backend.build(arrays["vertices"], arrays["faces"])
    after_build = memory.peak_bytes()
    for kind in rays:
        backend.cast(scene, prepared[kind], settings[kind])
    if points is not None:
        backend.contains(scene, points, backend.contains_variants[0])
    print(json.dumps({"build_peak_bytes": after_build - base, "peak_bytes": memory.peak_bytes() - base}))


def measure_memory(key, mesh, settings, args):
    """Runs `memory_worker` in a fresh interpreter and returns its figures."""
    command = [sys.executable, os.path.abspath(__file__), "--memory-worker", key, mesh, json.dumps(settings),
               "--cache", args.cache, "--shared", args.shared]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return {"error": (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[-1]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure_raycast_extras(args, mesh="330k"):
    """raycast's Python-side overhead (in this process) and its 10M-ray peak memory (in a
    fresh one), on the 330k-triangle mesh."""
    print(f"bench-python: raycast overhead and memory ({mesh})", file=sys.stderr, flush=True)
    arrays = data.load(mesh, args.cache, args.shared)
    overhead = raycast_extras.python_overhead(arrays["vertices"], arrays["faces"],
                                              raycast_extras.overhead_rays(arrays, args.overhead_rays),
                                              args.overhead_rounds)
    command = [sys.executable, os.path.abspath(__file__), "--raycast-memory-worker", mesh, "--memory-rays",
               str(args.memory_rays), "--cache", args.cache, "--shared", args.shared]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode == 0:
        peak = json.loads(done.stdout.strip().splitlines()[-1])
    else:
        peak = {"error": (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[-1]}
    return {"mesh": mesh, "overhead": overhead, "memory": peak}


def write_json(results, path):
    """Writes the results so far (after each mesh, so a long run keeps what it measured)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as out:
        json.dump(results, out, indent=1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", default=",".join(data.MESHES), help="comma-separated: bunny,330k,5M")
    parser.add_argument("--libraries", default=",".join(BACKENDS), help="comma-separated; the first is the reference")
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds per ray set (after a warm-up)")
    parser.add_argument("--build-rounds", type=int, default=3)
    parser.add_argument("--tune-rounds", type=int, default=3, help="rounds per setting when choosing settings")
    parser.add_argument("--contains-rounds", type=int, default=3)
    parser.add_argument("--no-memory", action="store_true", help="skip the fresh-process memory runs")
    parser.add_argument("--json", default=os.path.join(REPO, "build", "bench-python", "bench_python.json"))
    parser.add_argument("--cache", default=os.path.join(REPO, "build", "bench-python", "cache"))
    parser.add_argument("--shared", default=os.environ.get("RAYCAST_SHARED_DIR", os.path.join(REPO, "..", "shared")))
    parser.add_argument("--overhead-rays", type=int, default=1_000_000, help="rays of the Python-overhead figure")
    parser.add_argument("--overhead-rounds", type=int, default=9)
    parser.add_argument("--memory-rays", type=int, default=10_000_000, help="rays of raycast's own memory figure")
    parser.add_argument("--memory-worker", nargs=3, metavar=("LIBRARY", "MESH", "SETTINGS"), help=argparse.SUPPRESS)
    parser.add_argument("--raycast-memory-worker", metavar="MESH", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_worker:
        key, mesh, settings = args.memory_worker
        memory_worker(key, mesh, json.loads(settings), args)
        return
    if args.raycast_memory_worker:
        arrays = data.load(args.raycast_memory_worker, args.cache, args.shared)
        print(json.dumps(raycast_extras.memory_10m(arrays["vertices"], arrays["faces"], args.memory_rays)))
        return
    keys = args.libraries.split(",")
    unknown = [k for k in keys if k not in BACKENDS]
    if unknown:
        parser.error(f"--libraries: unknown {', '.join(unknown)}; known: {', '.join(BACKENDS)}")
    backends = [make_backend(k) for k in keys]
    results = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "command": " ".join(sys.argv),
               "threads": THREADS, "machine": platform.processor() or platform.machine(),
               "versions": report.versions(), "meshes": {}}
    for mesh in args.meshes.split(","):
        arrays = data.load(mesh, args.cache, args.shared)
        print(f"bench-python: {mesh} ({len(arrays['faces'])} triangles)", file=sys.stderr, flush=True)
        results["meshes"][mesh] = measure_mesh(mesh, arrays, backends, args)
        del arrays
        gc.collect()
        if not args.no_memory:
            for key, b in zip(keys, backends):
                settings = {kind: results["meshes"][mesh]["ray_sets"][kind]["libraries"][b.name]["settings"]
                            for kind in ("camera", "random")}
                results["meshes"][mesh]["libraries"][b.name]["memory"] = measure_memory(key, mesh, settings, args)
        write_json(results, args.json)
    if "raycast" in keys:
        results["raycast"] = measure_raycast_extras(args)
    write_json(results, args.json)
    print(report.markdown(results))
    print(f"bench-python: wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
