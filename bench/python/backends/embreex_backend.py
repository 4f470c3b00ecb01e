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
    # RTC_SCENE_FLAG_ROBUST (embreex's default) against none; how finely the rays are
    # split between the two threads.
    variants = {kind: [{"robust": robust, "chunks": chunks}
                       for robust in (True, False) for chunks in (THREADS, 8 * THREADS)]
                for kind in ("camera", "random")}

    def build(self, vertices, faces):
        scenes = {}
        for robust in (True, False):
            scene = rtcore_scene.EmbreeScene(robust=robust)
            TriangleMesh(scene, vertices.astype(np.float32), faces.astype(np.int32))
            # The scene is committed (its BVH built) on the first run.
            scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))
            scenes[robust] = scene
        return scenes

    def prepare(self, rays, settings):
        origins = full_origins(rays).astype(np.float32)
        directions = rays["directions"].reshape(-1, 3).astype(np.float32)
        bounds = np.linspace(0, len(origins), settings["chunks"] + 1).astype(int)
        return [(origins[s:e], directions[s:e]) for s, e in zip(bounds[:-1], bounds[1:])]

    def cast(self, scenes, prepared, settings):
        scene = scenes[settings["robust"]]
        parts = list(_POOL.map(lambda part: scene.run(part[0], part[1], output=True), prepared))
        return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}

    def hits(self, outputs, rays):
        triangle = outputs["primID"].astype(np.int64)
        t = np.where(triangle >= 0, outputs["tfar"].astype(np.float64), np.inf)
        return t, triangle
