"""embreex (Embree 4 through Cython): EmbreeScene.run casts its rays one by one with the
GIL released, so two threads each run a part of the rays."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from .base import THREADS, Backend, full_origins

_POOL = ThreadPoolExecutor(THREADS)


class Embreex(Backend):
    name = "embreex"
    # How finely the rays are split between the two threads. The scene keeps embreex's
    # default flag, RTC_SCENE_FLAG_ROBUST (as trimesh does): without it, runs on this
    # machine were faster on some ray sets and slower on others, within the noise.
    variants = {kind: [{"chunks": THREADS}, {"chunks": 8 * THREADS}] for kind in ("camera", "random")}

    def build(self, vertices, faces):
        scene = rtcore_scene.EmbreeScene(robust=True)
        TriangleMesh(scene, vertices.astype(np.float32), faces.astype(np.int32))
        # The scene is committed (its BVH built) on the first run.
        scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))
        return scene

    def prepare(self, rays, settings):
        origins = full_origins(rays).astype(np.float32)
        directions = rays["directions"].reshape(-1, 3).astype(np.float32)
        bounds = np.linspace(0, len(origins), settings["chunks"] + 1).astype(int)
        return [(origins[s:e], directions[s:e]) for s, e in zip(bounds[:-1], bounds[1:])]

    def cast(self, scene, prepared, settings):
        parts = list(_POOL.map(lambda part: scene.run(part[0], part[1], output=True), prepared))
        return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}

    def hits(self, outputs, rays):
        triangle = outputs["primID"].astype(np.int64)
        t = np.where(triangle >= 0, outputs["tfar"].astype(np.float64), np.inf)
        return t, triangle
