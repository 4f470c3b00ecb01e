"""raycast: exact ray queries on numpy arrays.

First hits that equal the C++ exact path bit for bit (double precision, watertight
triangles, ties to the lower object and triangle), any-hit tests, exact crossing
counts and parities, inside/outside tests of closed meshes, and the CSC 317 course's
id, depth and normal images, all on numpy arrays, without the GIL, on every core.
"""

from raycast._core import (Camera, InputError, __version__, get_output_cache_limit, get_threads, output_cache_bytes,
                           read_png, set_output_cache_limit, set_threads)
from raycast._scene import Hits, IntersectionLists, Scene, load_mesh, load_scene
from raycast.views import orbit_cameras, write_view

__all__ = [
    "Camera",
    "Hits",
    "InputError",
    "IntersectionLists",
    "Scene",
    "__version__",
    "get_output_cache_limit",
    "get_threads",
    "load_mesh",
    "load_scene",
    "orbit_cameras",
    "output_cache_bytes",
    "read_png",
    "set_output_cache_limit",
    "set_threads",
    "write_view",
]
