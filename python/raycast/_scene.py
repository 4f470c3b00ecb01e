"""raycast.Scene and its query results.

This layer only shapes arguments the numpy way (any leading shape, broadcasting,
float32 or float64 converted once, C-contiguous float64 read in place) and names
the argument in every ValueError. The queries themselves are the C++ library's,
reached through raycast._core.
"""

from __future__ import annotations

import os
from typing import Optional, Union

import numpy as np

from raycast import _core

ArrayLike = Union[np.ndarray, list, tuple, float]
PathLike = Union[str, os.PathLike]


class Hits:
    """First hits of rays, with the rays' leading shape.

    Attributes:
        t: float64 (...); the hit's ray parameter, inf on a miss.
        object: int32 (...); the object index, -1 on a miss.
        primitive: int32 (...); the triangle index within a mesh, -1 otherwise.
        uv: float64 (..., 2); barycentrics of a triangle hit (point = (1-u-v) a + u b + v c),
            (0, 0) for spheres, planes and misses.
        normal: float64 (..., 3); the unit normal as the object defines it (never flipped),
            zero on a miss.
    """

    __slots__ = ("t", "object", "primitive", "uv", "normal")

    def __init__(self, t, object, primitive, uv, normal):
        self.t = t
        self.object = object
        self.primitive = primitive
        self.uv = uv
        self.normal = normal

    @property
    def hit(self) -> np.ndarray:
        """bool (...): where a ray hit something (t < inf)."""
        return self.object >= 0

    def __repr__(self) -> str:
        hits = int(np.count_nonzero(self.object >= 0))
        return f"Hits(shape={self.t.shape}, hits={hits} of {self.t.size})"


class IntersectionLists:
    """Every crossing of every ray, sorted by t along each ray, in CSR form.

    The crossings of ray k (in the rays' flattened order) are entries
    offsets[k] .. offsets[k+1] - 1 of t, object and primitive.

    Attributes:
        offsets: int64 (N + 1,).
        t: float64; the crossing's ray parameter.
        object: int32; the object index.
        primitive: int32; the triangle index within a mesh, -1 otherwise.
        shape: the rays' leading shape.
    """

    __slots__ = ("offsets", "t", "object", "primitive", "shape")

    def __init__(self, offsets, t, object, primitive, shape):
        self.offsets = offsets
        self.t = t
        self.object = object
        self.primitive = primitive
        self.shape = shape

    def counts(self) -> np.ndarray:
        """int64 (...): the number of crossings of each ray."""
        return np.diff(self.offsets).reshape(self.shape)

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def __repr__(self) -> str:
        return f"IntersectionLists(shape={self.shape}, crossings={len(self.t)})"


def _real_array(value, name: str) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected a float64 or float32 array, got dtype {array.dtype}")
    return array


def _vector3(value, name: str) -> np.ndarray:
    array = _real_array(value, name)
    if array.shape != (3,):
        raise ValueError(f"{name}: expected 3 numbers, got shape {array.shape}")
    return array.astype(np.float64, copy=False)


def _rows(array: np.ndarray, count: int) -> np.ndarray:
    """(count, 3) float64 rows with unit column stride; a broadcast row stays a view."""
    rows = array.reshape(count, 3)
    if rows.strides[1] != rows.itemsize:
        rows = np.ascontiguousarray(rows)
    return rows


def _per_ray(value, name: str, shape: tuple, count: int) -> np.ndarray:
    array = _real_array(value, name).astype(np.float64, copy=False)
    try:
        array = np.broadcast_to(array, shape)
    except ValueError:
        raise ValueError(f"{name}: expected a scalar or an array of the rays' shape {shape}, got shape {array.shape}") from None
    return array.reshape(count)


def _ray_arguments(origins, directions, t_min, t_max):
    """The rays' leading shape and the (n, 3) / (n,) float64 views the core reads."""
    if directions is None:
        rays = _real_array(origins, "rays")
        if rays.ndim < 1 or rays.shape[-1] != 6:
            raise ValueError(f"rays: expected shape (..., 6) (origin, direction) when no directions are given, got {rays.shape}")
        shape = rays.shape[:-1]
        count = int(np.prod(shape))
        rows = np.ascontiguousarray(rays, dtype=np.float64).reshape(count, 6)
        origin_rows, direction_rows = rows[:, :3], rows[:, 3:]
    else:
        directions = _real_array(directions, "directions")
        if directions.ndim < 1 or directions.shape[-1] != 3:
            raise ValueError(f"directions: expected shape (..., 3), got {directions.shape}")
        shape = directions.shape[:-1]
        count = int(np.prod(shape))
        direction_rows = np.ascontiguousarray(directions, dtype=np.float64).reshape(count, 3)
        origins = _real_array(origins, "origins").astype(np.float64, copy=False)
        if origins.ndim < 1 or origins.shape[-1] != 3:
            raise ValueError(f"origins: expected shape (3,) or (..., 3), got {origins.shape}")
        try:
            origins = np.broadcast_to(origins, shape + (3,))
        except ValueError:
            raise ValueError(f"origins: shape {origins.shape} does not broadcast to the rays' shape {shape + (3,)}") from None
        origin_rows = _rows(origins, count)
    return (shape, origin_rows, direction_rows,
            _per_ray(t_min, "t_min", shape, count), _per_ray(t_max, "t_max", shape, count))


def _threads(threads: Optional[int]) -> int:
    if threads is None:
        return 0
    if not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads: expected a positive whole number or None, got {threads!r}")
    return int(threads)


class Scene:
    """A scene: a camera and objects, in the order they are added.

    An object's index is its position. A mesh is one object; its triangles are its
    primitives, numbered by their row in ``faces``. Every query releases the GIL, runs
    on every core (or ``threads``) and gives the same answer for any thread count.
    """

    def __init__(self):
        self._core = _core.Scene()

    @classmethod
    def _wrap(cls, core: _core.Scene) -> "Scene":
        scene = cls.__new__(cls)
        scene._core = core
        return scene

    # Objects

    def add_sphere(self, center: ArrayLike, radius: float) -> int:
        """Adds a sphere of positive radius; returns its object index. Its normal points outwards."""
        return self._core.add_sphere(_vector3(center, "center"), float(radius))

    def add_plane(self, point: ArrayLike, normal: ArrayLike) -> int:
        """Adds the plane through point with that (non-zero) normal; returns its object index."""
        return self._core.add_plane(_vector3(point, "point"), _vector3(normal, "normal"))

    def add_triangle(self, a: ArrayLike, b: ArrayLike, c: ArrayLike) -> int:
        """Adds the triangle (a, b, c); returns its object index. Normal: normalize((b-a) x (c-a))."""
        return self._core.add_triangle(_vector3(a, "a"), _vector3(b, "b"), _vector3(c, "c"))

    def add_mesh(self, vertices: ArrayLike, faces: ArrayLike) -> int:
        """Adds a triangle mesh as one object; returns its object index.

        Args:
            vertices: (n, 3) float64 or float32.
            faces: (m, 3) vertex indices of any integer type; row k is triangle k.
        """
        vertices = _real_array(vertices, "vertices")
        if vertices.size == 0:
            vertices = vertices.reshape(0, 3)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(f"vertices: expected shape (n, 3), got {vertices.shape}")
        faces = np.asarray(faces)
        if faces.size == 0:
            faces = faces.reshape(0, 3).astype(np.int64)
        if faces.dtype.kind not in "iu":
            raise ValueError(f"faces: expected an integer array, got dtype {faces.dtype}")
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"faces: expected shape (m, 3), got {faces.shape}")
        if faces.dtype == np.uint64 and faces.size and faces.max() > np.iinfo(np.int64).max:
            raise ValueError("faces: vertex index out of range")
        return self._core.add_mesh(np.ascontiguousarray(vertices, dtype=np.float64),
                                   np.ascontiguousarray(faces, dtype=np.int64))

    def __len__(self) -> int:
        return len(self._core)

    def object_type(self, object: int) -> str:
        """The type of an object: 'sphere', 'plane', 'triangle' or 'mesh'."""
        return self._core.object_type(int(object))

    @property
    def triangle_count(self) -> int:
        """Mesh triangles plus triangle objects."""
        return self._core.triangle_count

    @property
    def camera(self) -> _core.Camera:
        """The scene's camera (a raycast.Camera), used by render() when none is given."""
        return self._core.camera

    @camera.setter
    def camera(self, camera: _core.Camera) -> None:
        if not isinstance(camera, _core.Camera):
            raise ValueError(f"camera: expected a raycast.Camera, got {type(camera).__name__}")
        self._core.camera = camera

    def __repr__(self) -> str:
        kinds = [self._core.object_type(k) for k in range(min(len(self), 8))]
        more = ", ..." if len(self) > 8 else ""
        return f"Scene({len(self)} objects [{', '.join(kinds)}{more}], {self.triangle_count} triangles)"

    # Queries

    def cast_rays(self, origins: ArrayLike, directions: Optional[ArrayLike] = None, t_min: ArrayLike = 0.0,
                  t_max: ArrayLike = np.inf, *, threads: Optional[int] = None, accelerator: str = "bvh") -> Hits:
        """The first hit of each ray with t_min <= t <= t_max.

        Args:
            origins: (3,) for one origin shared by all rays, or any shape that broadcasts to
                the directions' (..., 3). Or Open3D's layout: one (..., 6) array of
                (origin, direction) rows, with directions left out.
            directions: (..., 3), any leading shape; not necessarily unit length (t is in
                units of the direction's length).
            t_min, t_max: scalars or arrays that broadcast to the leading shape.
            threads: threads for this call (default: raycast.set_threads, else every core).
            accelerator: "bvh" (the fast path) or "exhaustive" (the textbook loop over every
                object, the exact reference); both give the same answers, bit for bit.

        Returns:
            Hits with the leading shape. For every ray the result equals the C++ exact path
            (first_hit) bit for bit: t, normal, object and primitive; exact ties go to the lower
            object, then the lower triangle.

        Raises:
            ValueError: wrong shapes or dtypes, NaN or Inf in the rays, a zero direction, t_min > t_max.
        """
        shape, o, d, low, high = _ray_arguments(origins, directions, t_min, t_max)
        # Rays shaped (..., H, W, 3) are taken for an image's pixels: traced in 4 x 4 blocks.
        image_width = shape[-1] if len(shape) >= 2 else 0
        t, obj, prim, uv, normal = self._core.cast_rays(o, d, low, high, _threads(threads), accelerator, image_width)
        return Hits(t.reshape(shape), obj.reshape(shape), prim.reshape(shape),
                    uv.reshape(shape + (2,)), normal.reshape(shape + (3,)))

    def occluded(self, origins: ArrayLike, directions: Optional[ArrayLike] = None, t_min: ArrayLike = 0.0,
                 t_max: ArrayLike = np.inf, *, threads: Optional[int] = None) -> np.ndarray:
        """Whether each ray hits anything with t_min <= t <= t_max (the any-hit test).

        Takes the rays as cast_rays does. Uses the first-hit tests themselves, so for every
        ray ``occluded == (cast_rays(...).t < inf)``; it stops at the first hit it finds.

        Returns:
            bool array of the rays' leading shape.
        """
        shape, o, d, low, high = _ray_arguments(origins, directions, t_min, t_max)
        return self._core.occluded(o, d, low, high, _threads(threads)).view(np.bool_).reshape(shape)

    def count_intersections(self, origins: ArrayLike, directions: Optional[ArrayLike] = None, t_min: ArrayLike = 0.0,
                            t_max: ArrayLike = np.inf, *, threads: Optional[int] = None) -> np.ndarray:
        """The number of surfaces each ray crosses with t_min <= t <= t_max.

        Takes the rays as cast_rays does. Each triangle, sphere root and plane crossed counts
        once. The count is exact: a ray through an edge or a vertex shared by several
        triangles crosses exactly one of them (a consistent tie rule, simulation of
        simplicity, on exactly computed signs), so the parity on a closed mesh is odd from
        inside and even from outside, whatever the ray. Where a ray passes exactly through
        the boundary edge of an open mesh, that rule may give the crossing to the missing
        neighbour: count 0 where cast_rays, whose tests include edges, reports a hit.
        A tangent ray counts a sphere twice (its double root), keeping the parity even.

        Returns:
            int32 array of the rays' leading shape.
        """
        shape, o, d, low, high = _ray_arguments(origins, directions, t_min, t_max)
        return self._core.count_intersections(o, d, low, high, _threads(threads)).reshape(shape)

    def list_intersections(self, origins: ArrayLike, directions: Optional[ArrayLike] = None, t_min: ArrayLike = 0.0,
                           t_max: ArrayLike = np.inf, *, threads: Optional[int] = None) -> IntersectionLists:
        """Every crossing of every ray with t_min <= t <= t_max, sorted by t (then object,
        then triangle): exactly the crossings count_intersections counts, in CSR form.

        Takes the rays as cast_rays does; rays are numbered in their flattened (C) order.
        """
        shape, o, d, low, high = _ray_arguments(origins, directions, t_min, t_max)
        offsets, t, obj, prim = self._core.list_intersections(o, d, low, high, _threads(threads))
        return IntersectionLists(offsets, t, obj, prim, shape)

    def contains(self, points: ArrayLike, object: int, *, threads: Optional[int] = None) -> np.ndarray:
        """Whether each point is inside the closed mesh ``object``, by the exact parity of one
        ray per point (see count_intersections). A point within rounding distance of the
        surface may go either way.

        Args:
            points: (..., 3), float64 or float32.
            object: the index of a closed mesh: every edge shared by exactly two triangles
                that run it in opposite directions, vertices matched by position (so an STL
                file, which lists every corner anew, is closed when its surface is). The
                check welds the mesh's vertices once, at the first call for that object;
                later calls reuse its verdict (objects never change once added).

        Returns:
            bool array of the points' leading shape.

        Raises:
            ValueError: bad points, or the object is not a closed mesh.
        """
        points = _real_array(points, "points")
        if points.ndim < 1 or points.shape[-1] != 3:
            raise ValueError(f"points: expected shape (..., 3), got {points.shape}")
        shape = points.shape[:-1]
        rows = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        bad = ~(np.isfinite(rows) & (np.abs(rows) <= 1e60)).all(axis=1)
        if bad.any():
            raise ValueError(f"points: point {int(np.flatnonzero(bad)[0])} has a component that is not finite "
                             "or exceeds 1e60 in magnitude")
        return self._core.contains(rows, int(object), _threads(threads)).view(np.bool_).reshape(shape)

    def render(self, width: int = 640, height: int = 360, camera: Optional[_core.Camera] = None, *,
               threads: Optional[int] = None) -> dict:
        """The course's false-colour images of one viewing ray per pixel (min_t = 1).

        Returns:
            {"id": uint8 (H, W, 3), "depth": uint8 (H, W), "normal": uint8 (H, W, 3)}, equal to
            the images ``raycast render`` writes for the same scene and size.
        """
        if camera is not None and not isinstance(camera, _core.Camera):
            raise ValueError(f"camera: expected a raycast.Camera or None, got {type(camera).__name__}")
        id_image, depth, normal = self._core.render(int(width), int(height), camera, _threads(threads))
        return {"id": id_image, "depth": depth, "normal": normal}


def load_scene(path: PathLike) -> Scene:
    """Reads a scene file (the course's JSON) and the meshes it names.

    Raises:
        raycast.InputError: with the command's "FILE: FIELD: PROBLEM" message.
    """
    return Scene._wrap(_core.load_scene(os.fspath(path)))


def load_mesh(path: PathLike):
    """Reads a mesh file (.stl, .obj, .ply, .gltf, .glb, as the command does).

    Face k is the file's triangle k, corners in the file's order. STL, which has no
    vertex indices, lists a point again in every triangle that meets there: within
    each block of 20,000 triangles the corners with the same coordinate bits share
    one vertex (numbered in order of first appearance); every coordinate is the
    file's exactly.

    Returns:
        (vertices, faces): (n, 3) float64 and (m, 3) int32 arrays.

    Raises:
        raycast.InputError: with the command's "FILE: FIELD: PROBLEM" message.
    """
    return _core.load_mesh(os.fspath(path))
