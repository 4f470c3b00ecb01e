#!/usr/bin/env python3
"""raycast-batch: views per second of the same batch run locally and on a local Ray
cluster (2 CPUs on 127.0.0.1, started here), and Ray's overhead per task.

    .venv/bin/python bench/batch/bench_batch.py [--views N] [--width W] [--height H] [--repeats R]

The batch: two generated scenes (spheres, planes and a triangle; a torus of about 20 000
triangles and a sphere), N orbit views each, PNG id/depth/normal. Every run writes into a
fresh folder (nothing skipped); each figure is the median of R runs, as the tool's summary
reports it (from reading the manifest to the last file), and for Ray also without the
driver's connection to the cluster (ray.init). The per-task overhead is the batch's own
task (raycast._batch_ray.render_task) run with no views on warm workers (scene cached):
400 submitted at once (seconds per task of the cluster's throughput) and 50 one after the
other (the round trip of one task).
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # keep the cluster on 127.0.0.1 (read at import)
REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python" / "tests"))

from batch_helpers import BATCH, make_scenes, write_manifest  # noqa: E402


def run(manifest: pathlib.Path, folder: pathlib.Path, *options) -> dict:
    summary = folder / "summary.json"
    subprocess.run(BATCH + [str(manifest), "--quiet", "--summary", str(summary), *options], check=True,
                   stdout=subprocess.DEVNULL)
    return json.loads(summary.read_text())


def median_run(root: pathlib.Path, scenes: dict, args, name: str, *options, size=None) -> dict:
    width, height = size or (args.width, args.height)
    results = []
    for k in range(args.repeats):
        folder = root / f"{name}-{k}"
        folder.mkdir()
        jobs = [{"scene": str(scenes[s]), "views": {"orbit": args.views}, "width": width,
                 "height": height, "output": s} for s in ("shapes", "mesh")]
        results.append(run(write_manifest(folder / "m.json", jobs), folder, *options))
        assert results[-1]["failures"] == [] and results[-1]["skipped"] == 0
    views = results[0]["rendered"]
    seconds = statistics.median(r["seconds"] for r in results)
    working = statistics.median(r["seconds"] - r.get("connect_seconds", 0) for r in results)
    return {"seconds": seconds, "working_seconds": working, "views": views, "views_per_second": views / seconds,
            "working_views_per_second": views / working, "tasks": results[0].get("tasks")}


def task_overhead(ray, manifest: pathlib.Path, tasks: int = 400, trips: int = 50) -> dict:
    from raycast._batch_ray import render_task
    from raycast._manifest import load_manifest

    job = load_manifest(manifest)[1]  # the mesh scene
    remote = ray.remote(num_cpus=1)(render_task)
    ray.get([remote.remote(job, [], False) for _ in range(20)])  # workers up, scene in their caches
    start = time.perf_counter()
    results = ray.get([remote.remote(job, [], False) for _ in range(tasks)])
    throughput = (time.perf_counter() - start) / tasks
    assert all(r["error"] is None and r["loads"] == 0 for r in results)
    start = time.perf_counter()
    for _ in range(trips):
        ray.get(remote.remote(job, [], False))
    round_trip = (time.perf_counter() - start) / trips
    return {"tasks": tasks, "throughput_ms": throughput * 1e3, "round_trip_ms": round_trip * 1e3}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--views", type=int, default=200, help="orbit views per scene (default 200)")
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--height", type=int, default=90)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    import ray

    with tempfile.TemporaryDirectory(prefix="bench-batch-") as temporary:
        root = pathlib.Path(temporary)
        scenes = make_scenes(root / "scenes", major=200, minor=50)
        rows = {"local": median_run(root, scenes, args, "local")}
        ray.init(address="local", num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1",
                 log_to_driver=False)
        address = ray.get_runtime_context().gcs_address
        try:
            rows["ray (default chunks)"] = median_run(root, scenes, args, "ray", "--ray", address)
            overhead = task_overhead(ray, root / "ray-0" / "m.json")
        finally:
            ray.shutdown()

    print(f"batch: 2 scenes x {args.views} views, {args.width}x{args.height} PNG id/depth/normal, "
          f"median of {args.repeats} runs, {os.cpu_count()} cores, Ray {ray.__version__} (2 CPUs, 127.0.0.1)")
    print(f"{'run':24} {'tasks':>6} {'seconds':>9} {'views/s':>9} {'connected s':>12} {'views/s':>9}")
    for name, row in rows.items():
        print(f"{name:24} {row['tasks'] or '-':>6} {row['seconds']:9.3f} {row['views_per_second']:9.1f} "
              f"{row['working_seconds']:12.3f} {row['working_views_per_second']:9.1f}")
    print(f"per-task overhead on Ray (no views, warm workers): {overhead['throughput_ms']:.2f} ms per task "
          f"at full load ({overhead['tasks']} at once on 2 CPUs), {overhead['round_trip_ms']:.2f} ms one task's round trip")
    ray_row, local = rows["ray (default chunks)"], rows["local"]
    print(f"ray / local views per second: {ray_row['views_per_second'] / local['views_per_second']:.2f} "
          f"(connected: {ray_row['working_views_per_second'] / local['views_per_second']:.2f})")
    print(json.dumps({"args": vars(args), "rows": rows, "per_task_overhead": overhead}))


if __name__ == "__main__":
    main()
