"""Open3D 0.20's RaycastingScene (Embree 4 inside, float32 rays as (..., 6) tensors)."""

import numpy as np
import open3d as o3d

from .base import THREADS, Backend, full_origins


class Open3D(Backend):
    name = "Open3D"
    # compute_occupancy's docs: "Use a higher value if you notice errors".
    contains_variants = [{"nsamples": 1}, {"nsamples": 3}]

    def build(self, vertices, faces):
        scene = o3d.t.geometry.RaycastingScene(nthreads=THREADS)
        scene.add_triangles(o3d.core.Tensor.from_numpy(vertices.astype(np.float32)),
                            o3d.core.Tensor.from_numpy(faces.astype(np.uint32)))
        # The scene is committed (its BVH built) on the first query.
        scene.cast_rays(o3d.core.Tensor(np.zeros((1, 6), np.float32)), nthreads=THREADS)
        return scene

    def prepare(self, rays, settings):
        return np.concatenate([full_origins(rays), rays["directions"].reshape(-1, 3)],
                              axis=1).astype(np.float32)

    def cast(self, scene, prepared, settings):
        answer = scene.cast_rays(o3d.core.Tensor.from_numpy(prepared), nthreads=THREADS)
        return {key: value.numpy() for key, value in answer.items()}

    def hits(self, outputs, rays):
        t = outputs["t_hit"].astype(np.float64)
        triangle = np.where(np.isfinite(t), outputs["primitive_ids"].astype(np.int64), -1)
        return t, triangle

    def prepare_points(self, points, settings):
        return points.astype(np.float32)

    def contains(self, scene, prepared, settings):
        occupancy = scene.compute_occupancy(o3d.core.Tensor.from_numpy(prepared),
                                            nthreads=THREADS, nsamples=settings["nsamples"])
        return occupancy.numpy() > 0.5
