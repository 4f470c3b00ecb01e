"""trimesh with embreex (trimesh.ray.ray_pyembree.RayMeshIntersector): first hits by
intersects_location(multiple_hits=False), inside tests by contains_points. trimesh has no
thread setting; its own numpy code is single-threaded, so two threads can each take a
part of the rays (one of the variants tried)."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import trimesh
from trimesh.ray.ray_pyembree import RayMeshIntersector

from .base import THREADS, Backend, full_origins

_POOL = ThreadPoolExecutor(THREADS)


def _split(arrays, parts):
    bounds = np.linspace(0, len(arrays[0]), parts + 1).astype(int)
    return [tuple(a[s:e] for a in arrays) for s, e in zip(bounds[:-1], bounds[1:])]


class Trimesh(Backend):
    name = "trimesh + embreex"
    variants = {kind: [{"parts": 1}, {"parts": THREADS}] for kind in ("camera", "random")}
    contains_variants = [{"parts": 1}, {"parts": THREADS}]

    def build(self, vertices, faces):
        intersector = RayMeshIntersector(trimesh.Trimesh(vertices, faces, process=False))
        # The Embree scene is made and committed on the first query.
        intersector.intersects_first(np.zeros((1, 3)), np.ones((1, 3)))
        return intersector

    def prepare(self, rays, settings):
        return _split((full_origins(rays), rays["directions"].reshape(-1, 3)), settings["parts"])

    def cast(self, intersector, prepared, settings):
        def first_hits(part):
            return intersector.intersects_location(part[0], part[1], multiple_hits=False)
        parts = list(_POOL.map(first_hits, prepared))
        offsets = np.cumsum([0] + [len(part[0]) for part in prepared])
        return {"locations": np.concatenate([p[0] for p in parts]),
                "index_ray": np.concatenate([p[1] + o for p, o in zip(parts, offsets)]),
                "index_tri": np.concatenate([p[2] for p in parts])}

    def hits(self, outputs, rays):
        origins = full_origins(rays)
        directions = rays["directions"].reshape(-1, 3)
        t = np.full(len(directions), np.inf)
        triangle = np.full(len(directions), -1, dtype=np.int64)
        ray = outputs["index_ray"]
        d = directions[ray]
        t[ray] = np.einsum("ij,ij->i", outputs["locations"] - origins[ray], d) / np.einsum("ij,ij->i", d, d)
        triangle[ray] = outputs["index_tri"]
        return t, triangle

    def prepare_points(self, points, settings):
        return _split((points,), settings["parts"])

    def contains(self, intersector, prepared, settings):
        return np.concatenate(list(_POOL.map(lambda part: intersector.contains_points(part[0]), prepared)))
