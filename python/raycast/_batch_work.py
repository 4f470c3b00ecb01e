"""What a batch does for one job, wherever it runs: which views are still to do, the
job's cameras, one chunk of views written, cameras.json, and stale temporaries swept.

A view is complete when all its files exist: the library writes them to temporary
names and renames them into place only when every one is written, so a file that
exists is whole, and the last rename comes after the last write.
"""

from __future__ import annotations

import os
import pathlib
from collections import OrderedDict
from typing import Dict, List, Sequence

from raycast import _core
from raycast._manifest import Job
from raycast._scene import Scene, load_scene
from raycast.views import orbit_cameras, view_folder_name, write_cameras_listing, write_view

LISTING = "cameras.json"


def view_folder(job: Job, view: int) -> pathlib.Path:
    return job.output / view_folder_name(view)


def pending_views(job: Job) -> List[int]:
    """The views of the job whose files are not all there."""
    names = job.file_names
    return [k for k in range(job.view_count)
            if not all((view_folder(job, k) / name).is_file() for name in names)]


def listing_missing(job: Job) -> bool:
    return not (job.output / LISTING).is_file()


def sweep_temporaries(job: Job) -> None:
    """Removes temporaries a killed process left behind (".NAME.tmp-PID"); call it only when no
    one writes into the job's output."""
    folders = [job.output] + [view_folder(job, k) for k in range(job.view_count)]
    for folder in folders:
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for entry in entries:
            if entry.name.startswith(".") and ".tmp-" in entry.name:
                pathlib.Path(entry.path).unlink(missing_ok=True)


def job_cameras(scene: Scene, job: Job) -> List[_core.Camera]:
    """The job's cameras: the listed ones, or the orbit of ``raycast render --orbit N``."""
    return orbit_cameras(scene, job.orbit) if job.orbit else list(job.cameras)


class SceneCache:
    """The last few scenes loaded by this process, each with its BVH built once, keyed by
    path and the file's size and modification time (an edited scene is read again)."""

    def __init__(self, size: int = 2):
        self.size = size
        self.scenes: "OrderedDict[tuple, Scene]" = OrderedDict()
        self.loads = 0

    def get(self, path: str, bvh_threads: int) -> Scene:
        stat = os.stat(path)  # a missing file fails here with the path in the message
        key = (path, stat.st_size, stat.st_mtime_ns)
        if key in self.scenes:
            self.scenes.move_to_end(key)
            return self.scenes[key]
        scene = load_scene(path)
        _core.build_bvh(scene._core, bvh_threads)
        self.loads += 1
        self.scenes[key] = scene
        while len(self.scenes) > self.size:
            self.scenes.popitem(last=False)
        return scene


def error_message(error: BaseException) -> str:
    """The one-line message of a job's failure."""
    if isinstance(error, OSError) and error.filename:
        return f"{error.filename}: {error.strerror or error}"
    return " ".join(str(error).split()) or type(error).__name__


def render_chunk(scene: Scene, cameras: Sequence[_core.Camera], job: Job, views: Sequence[int], threads: int) -> None:
    for k in views:
        write_view(scene, cameras[k], view_folder(job, k), job.width, job.height, job.format, job.passes,
                   threads=threads)


def write_listing(job: Job, cameras: Sequence[_core.Camera]) -> None:
    """cameras.json as ``raycast render --orbit`` writes it (the same bytes for the same scene path)."""
    job.output.mkdir(parents=True, exist_ok=True)
    write_cameras_listing(job.output / LISTING, job.scene, cameras)


def job_summary(job: Job) -> Dict:
    return {"job": job.index, "scene": job.scene, "output": os.fspath(job.output), "views": job.view_count,
            "rendered": 0, "skipped": 0, "error": None}
