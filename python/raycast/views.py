"""Views as ``raycast render`` writes them: one view's files, orbits and cameras.json.

Everything here forwards to the C++ library (view_files.h, orbit.h), the code the
command itself runs, so a view written here has the command's bytes for the same camera.
"""

from __future__ import annotations

import os
from typing import List, Optional, Sequence

from raycast import _core
from raycast._scene import ArrayLike, PathLike, Scene

FORMATS = ("png", "ppm", "npy", "exr")


def pass_names(format: str) -> List[str]:
    """The passes of a format: id, depth, normal for png/ppm; the float passes for npy/exr."""
    return _core.view_pass_names(format)


def view_file_names(format: str, passes: Optional[Sequence[str]] = None) -> List[str]:
    """The names of the files one view writes into its folder (passes None: all of the format)."""
    return _core.view_file_names(format, list(passes or []))


def view_folder_name(view: int) -> str:
    """The folder of view k of an orbit or a batch job: 0000, 0001, ..."""
    return _core.view_folder_name(int(view))


def orbit_cameras(scene: Scene, count: int, camera: Optional[_core.Camera] = None,
                  centre: Optional[ArrayLike] = None, up: Optional[ArrayLike] = None) -> List[_core.Camera]:
    """The views of ``raycast render --orbit count``: camera (default: the scene's) turned about
    the line through centre (default: the command's, default_orbit_centre) along up (default:
    the camera's up, v). View 0 is the camera itself."""
    camera = scene.camera if camera is None else camera
    if centre is None:
        centre = _core.default_orbit_centre(scene._core, camera)
    if up is None:
        up = camera.v
    return _core.orbit_cameras(camera, [float(x) for x in centre], [float(x) for x in up], int(count))


def write_view(scene: Scene, camera: _core.Camera, folder: PathLike, width: int, height: int,
               format: str = "png", passes: Optional[Sequence[str]] = None, *, threads: Optional[int] = None) -> None:
    """Casts one view and writes its files into folder (created if missing), all or none, as
    ``raycast render`` writes them (id/depth/normal images, or the float passes as NPY or EXR).

    Raises:
        ValueError: an unknown format or pass, a size that is not positive.
        raycast.InputError: a folder that cannot be written.
    """
    _core.write_view(scene._core, camera, os.fspath(folder), int(width), int(height), format,
                     list(passes or []), 0 if threads is None else int(threads))


def write_cameras_listing(path: PathLike, scene_path: str, cameras: Sequence[_core.Camera]) -> None:
    """Writes cameras.json (the scene path and each view's folder and camera) atomically, as
    ``raycast render --orbit`` writes it."""
    _core.write_cameras_listing(os.fspath(path), scene_path, list(cameras))
