"""A batch on this machine: one process, a thread per core, each scene loaded and its BVH
built once (on every core), then its views written one per thread (the GIL is released
while a view is cast)."""

from __future__ import annotations

import concurrent.futures as futures
from typing import Callable, Dict, List

from raycast._batch_work import (SceneCache, error_message, job_cameras, listing_missing, render_chunk,
                                 write_listing)
from raycast._manifest import Job


def run_local(jobs: List[Job], todo: Dict[int, List[int]], summaries: Dict[int, dict], workers: int,
              advance: Callable[[int], None]) -> None:
    """Writes the views in todo (job index -> view indices); fills each job's summary. On Ctrl-C
    the views under way finish (their files are whole), the others are left, and
    KeyboardInterrupt is raised again."""
    cache = SceneCache(size=1)
    with futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="raycast-batch") as pool:
        for job in jobs:
            views, summary = todo[job.index], summaries[job.index]
            if not views and not listing_missing(job):
                continue
            try:
                scene = cache.get(job.scene, 0)
                cameras = job_cameras(scene, job)
            except Exception as error:
                summary["error"] = error_message(error)
                continue
            running = {pool.submit(render_chunk, scene, cameras, job, [k], 1): k for k in views}
            counted = set()
            try:
                for done in futures.as_completed(running):
                    if done.cancelled():
                        continue
                    error = done.exception()
                    if error is not None:
                        if summary["error"] is None:
                            summary["error"] = error_message(error)
                        for other in running:
                            other.cancel()
                        continue
                    summary["rendered"] += 1
                    counted.add(done)
                    advance(1)
            except KeyboardInterrupt:
                for other in running:
                    other.cancel()
                futures.wait(running)
                # The views under way when Ctrl-C came were finished: count them too.
                summary["rendered"] += sum(1 for done in running if done not in counted and not done.cancelled()
                                           and done.exception() is None)
                raise
            if summary["error"] is None:
                try:
                    write_listing(job, cameras)
                except Exception as error:
                    summary["error"] = error_message(error)
