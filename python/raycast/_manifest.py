"""The batch manifest: JSON listing jobs, checked field by field before anything runs.

A manifest is {"jobs": [JOB, ...]}; each job is
    {"scene": "scene.json", "views": {"orbit": N} or [CAMERA, ...], "width": W, "height": H,
     "output": "folder", "format": "png", "passes": ["id", "depth", "normal"]}
with format and passes optional (png; every pass of the format). CAMERA is a camera of the
scene format ({"type": "perspective", "eye", "look", "up", "focal_length", "width",
"height"}). Relative paths are relative to the manifest's folder. Errors are ManifestErrors
reading "MANIFEST: FIELD: PROBLEM", like the library's InputError.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
from dataclasses import dataclass, field
from typing import List

from raycast import _core
from raycast.views import FORMATS, pass_names, view_file_names

MAX_PIXELS = 1 << 28  # the library's default_max_pixels
MAX_ORBIT = 10000  # as raycast render --orbit
JOB_KEYS = {"scene", "views", "width", "height", "output", "format", "passes"}
CAMERA_KEYS = {"type", "eye", "look", "up", "focal_length", "width", "height"}


class ManifestError(ValueError):
    """A manifest that cannot be run: the message names the file, the field and the problem."""


@dataclass
class Job:
    """One job of a manifest, checked: a scene, its views and where their files go."""

    index: int
    scene: str  # the scene file, resolved against the manifest's folder
    orbit: int  # views of an orbit of the scene's camera, or 0 when cameras are listed
    cameras: List[_core.Camera] = field(default_factory=list)  # the listed cameras
    width: int = 0
    height: int = 0
    format: str = "png"
    passes: List[str] = field(default_factory=list)
    output: pathlib.Path = pathlib.Path(".")

    @property
    def view_count(self) -> int:
        return self.orbit or len(self.cameras)

    @property
    def file_names(self) -> List[str]:
        """The files each view of this job writes into its folder."""
        return view_file_names(self.format, self.passes)


def _describe(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


class _Reader:
    def __init__(self, file: str):
        self.file = file

    def fail(self, where: str, problem: str):
        raise ManifestError(f"{self.file}: {where}: {problem}" if where else f"{self.file}: {problem}")

    def member(self, parent: dict, key: str, where: str):
        if key not in parent:
            self.fail(f"{where}.{key}" if where else key, "missing")
        return parent[key]

    def whole(self, value, where: str, most: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            self.fail(where, f"must be a positive whole number, got {_describe(value)}")
        if value > most:
            self.fail(where, f"must be at most {most}, got {value}")
        return value

    def string(self, value, where: str) -> str:
        if not isinstance(value, str) or not value:
            self.fail(where, f"must be a non-empty string, got {_describe(value)}")
        return value

    def number(self, value, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(where, f"must be a finite number, got {_describe(value)}")
        return float(value)

    def vector3(self, value, where: str) -> List[float]:
        if not isinstance(value, list) or len(value) != 3:
            self.fail(where, f"must be an array of 3 numbers, got {_describe(value)}")
        return [self.number(x, f"{where}[{k}]") for k, x in enumerate(value)]

    def camera(self, value, where: str) -> _core.Camera:
        if not isinstance(value, dict):
            self.fail(where, f"must be a camera object of the scene format, got {_describe(value)}")
        unknown = sorted(set(value) - CAMERA_KEYS)
        if unknown:
            self.fail(f"{where}.{unknown[0]}", f"unknown camera field (expected {', '.join(sorted(CAMERA_KEYS))})")
        kind = self.member(value, "type", where)
        if kind != "perspective":
            self.fail(f"{where}.type", f'unknown camera type {_describe(kind)} (expected "perspective")')
        fields = {key: self.vector3(self.member(value, key, where), f"{where}.{key}") for key in ("eye", "look", "up")}
        for key in ("focal_length", "width", "height"):
            fields[key] = self.number(self.member(value, key, where), f"{where}.{key}")
            if not fields[key] > 0:
                self.fail(f"{where}.{key}", f"must be a positive number, got {_describe(value[key])}")
        try:
            # The scene reader's make_camera, so a listed camera is the scene file's camera bit for bit.
            return _core.Camera(fields["eye"], fields["look"], fields["up"], fields["focal_length"],
                                fields["width"], fields["height"])
        except ValueError as error:
            self.fail(where, str(error))

    def job(self, value, index: int, folder: pathlib.Path) -> Job:
        where = f"jobs[{index}]"
        if not isinstance(value, dict):
            self.fail(where, f"must be a JSON object, got {_describe(value)}")
        unknown = sorted(set(value) - JOB_KEYS)
        if unknown:
            self.fail(f"{where}.{unknown[0]}", f"unknown job field (expected {', '.join(sorted(JOB_KEYS))})")
        scene = self.string(self.member(value, "scene", where), f"{where}.scene")
        views = self.member(value, "views", where)
        orbit, cameras = 0, []
        if isinstance(views, dict):
            if set(views) != {"orbit"}:
                self.fail(f"{where}.views", f'must be {{"orbit": N}} or a list of cameras, got {_describe(views)}')
            orbit = self.whole(views["orbit"], f"{where}.views.orbit", MAX_ORBIT)
        elif isinstance(views, list):
            if not views:
                self.fail(f"{where}.views", "must list at least one camera")
            cameras = [self.camera(camera, f"{where}.views[{k}]") for k, camera in enumerate(views)]
        else:
            self.fail(f"{where}.views", f'must be {{"orbit": N}} or a list of cameras, got {_describe(views)}')
        width = self.whole(self.member(value, "width", where), f"{where}.width", 1 << 30)
        height = self.whole(self.member(value, "height", where), f"{where}.height", 1 << 30)
        if width * height > MAX_PIXELS:
            self.fail(f"{where}.width", f"{width}x{height} exceeds the limit of {MAX_PIXELS} pixels")
        output = self.string(self.member(value, "output", where), f"{where}.output")
        fmt = value.get("format", "png")
        if fmt not in FORMATS:
            self.fail(f"{where}.format", f"must be one of {', '.join(FORMATS)}, got {_describe(fmt)}")
        known = pass_names(fmt)
        passes = value.get("passes", known)
        if not isinstance(passes, list) or not passes:
            self.fail(f"{where}.passes", f"must be a non-empty list of pass names, got {_describe(passes)}")
        for k, name in enumerate(passes):
            if name not in known:
                self.fail(f"{where}.passes[{k}]", f"must be one of {', '.join(known)} for format {fmt}, got {_describe(name)}")
        if len(set(passes)) != len(passes):
            self.fail(f"{where}.passes", f"lists a pass twice: {_describe(passes)}")
        return Job(index=index, scene=os.fspath(folder / scene), orbit=orbit, cameras=cameras, width=width,
                   height=height, format=fmt, passes=list(passes), output=(folder / output).resolve())


def load_manifest(path: os.PathLike | str) -> List[Job]:
    """Reads and checks a manifest; raises ManifestError naming the file, the field and the problem."""
    file = os.fspath(path)
    reader = _Reader(file)
    try:
        text = pathlib.Path(file).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reader.fail("", f"cannot read the manifest ({getattr(error, 'strerror', None) or error})")
    try:
        root = json.loads(text)
    except json.JSONDecodeError as error:
        reader.fail("", f"not valid JSON: line {error.lineno} column {error.colno}: {error.msg}")
    if not isinstance(root, dict):
        reader.fail("", f'must be a JSON object {{"jobs": [...]}}, got {_describe(root)}')
    unknown = sorted(set(root) - {"jobs"})
    if unknown:
        reader.fail(unknown[0], 'unknown field (expected "jobs")')
    jobs = reader.member(root, "jobs", "")
    if not isinstance(jobs, list) or not jobs:
        reader.fail("jobs", f"must be a non-empty list of jobs, got {_describe(jobs)}")
    folder = pathlib.Path(file).resolve().parent
    checked = [reader.job(job, k, folder) for k, job in enumerate(jobs)]
    outputs: dict = {}
    for job in checked:
        if job.output in outputs:
            reader.fail(f"jobs[{job.index}].output", f"is also the output of jobs[{outputs[job.output]}] ({job.output})")
        outputs[job.output] = job.index
    return checked

