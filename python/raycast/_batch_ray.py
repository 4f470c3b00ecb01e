"""A batch on a Ray cluster: each task is one scene and a chunk of its views.

The scene reaches the workers as a path (the manifest's files on a filesystem every node
sees, as the outputs are): a worker process keeps the scenes it loaded, each with its BVH,
in a cache keyed by path, so the following chunks of the same scene on that worker load
nothing. Tasks are retried by Ray when their worker dies (max_retries); a retried chunk
rewrites whole views through the same atomic renames, so no partial file is ever seen.
A bad scene is not an error of the task: the task returns the one-line message, so that
Ray does not retry it and the other jobs go on.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from typing import Callable, Dict, List

from raycast._batch_work import (SceneCache, error_message, job_cameras, listing_missing, render_chunk,
                                 write_listing)
from raycast._manifest import Job

# The scenes this worker process has loaded (one Ray worker runs one task at a time).
_worker_scenes = SceneCache(size=2)


def render_task(job: Job, views: List[int], listing: bool) -> dict:
    """One task: the chunk's views of one job (and cameras.json when asked). Each task holds one
    CPU, so it casts on one thread."""
    loads = _worker_scenes.loads
    try:
        scene = _worker_scenes.get(job.scene, 1)
        cameras = job_cameras(scene, job)
        render_chunk(scene, cameras, job, views, 1)
        if listing:
            write_listing(job, cameras)
        return {"pid": os.getpid(), "views": len(views), "error": None, "loads": _worker_scenes.loads - loads}
    except Exception as error:
        return {"pid": os.getpid(), "views": 0, "error": error_message(error), "loads": _worker_scenes.loads - loads}


def chunks_of(views: List[int], size: int) -> List[List[int]]:
    return [views[k:k + size] for k in range(0, len(views), size)]


def run_ray(jobs: List[Job], todo: Dict[int, List[int]], summaries: Dict[int, dict], address: str,
            workers: int, chunk: int, retries: int, advance: Callable[[int], None]) -> dict:
    """Runs the views in todo on the cluster at address ("auto": the running one); returns facts
    about the run: the seconds spent connecting, tasks, scene loads by the workers (a worker loads a scene once, however many
    of its chunks it runs), the worker pids that ran them, the cluster's CPUs."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs Ray: pip install 'raycast[ray]'") from None
    # Ray prints its notices (a worker died, ...) to stdout, where the summary goes: to stderr with them.
    with contextlib.redirect_stdout(sys.stderr):
        connected = not ray.is_initialized()
        start = time.perf_counter()
        if connected:
            try:
                ray.init(address=address, log_to_driver=False)
            except Exception as error:  # Ray raises ConnectionError, ValueError, ... for an unusable address
                raise RuntimeError(f"--ray {address}: cannot connect to a Ray cluster ({error_message(error)})") from None
        connect_seconds = time.perf_counter() - start
        try:
            return {**_run(ray, jobs, todo, summaries, workers, chunk, retries, advance),
                    "connect_seconds": round(connect_seconds, 6)}
        finally:
            if connected:
                ray.shutdown()


def _run(ray, jobs, todo, summaries, workers, chunk, retries, advance) -> dict:
    cpus = int(ray.cluster_resources().get("CPU", 1))
    in_flight = 2 * (workers or cpus)
    remote = ray.remote(num_cpus=1, max_retries=retries)(render_task)

    # Every chunk of every job, in job order; cameras.json goes with a job's first chunk.
    pending = []
    for job in jobs:
        views = todo[job.index]
        if not views and not listing_missing(job):
            continue
        size = chunk or max(1, min(64, -(-len(views) // (4 * cpus))))
        for n, part in enumerate(chunks_of(views, size) or [[]]):
            pending.append((job, part, n == 0))
    pending.reverse()

    running: Dict = {}
    pids = set()
    tasks = loads = 0
    while pending or running:
        while pending and len(running) < in_flight:
            job, part, listing = pending.pop()
            if summaries[job.index]["error"] is None:
                running[remote.remote(job, part, listing)] = job
                tasks += 1
        if not running:
            break
        try:
            ready, _ = ray.wait(list(running), num_returns=1)
        except KeyboardInterrupt:
            for ref in running:
                ray.cancel(ref, force=True)
            raise
        for ref in ready:
            job = running.pop(ref)
            summary = summaries[job.index]
            try:
                result = ray.get(ref)
            except Exception as error:  # the task's worker died more often than max_retries allows
                result = {"pid": None, "views": 0, "error": error_message(error), "loads": 0}
            pids.add(result["pid"])
            loads += result["loads"]
            if result["error"] is not None and summary["error"] is None:
                summary["error"] = result["error"]
            summary["rendered"] += result["views"]
            advance(result["views"])
    return {"tasks": tasks, "scene_loads": loads, "worker_pids": sorted(p for p in pids if p is not None),
            "cluster_cpus": cpus}
