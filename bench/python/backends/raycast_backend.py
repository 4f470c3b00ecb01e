"""raycast, the package under test (issue 8's API): Scene.add_mesh, Scene.cast_rays,
Scene.contains, each with threads= set per call."""

import numpy as np
import raycast

from .base import THREADS, Backend


class Raycast(Backend):
    name = "raycast"
    # Scene.contains is measured when the installed package has it.
    contains_variants = [{}] if hasattr(raycast.Scene, "contains") else None

    def build(self, vertices, faces):
        scene = raycast.Scene()
        scene.add_mesh(vertices, faces)
        # One ray, in case the acceleration structure is built on the first query.
        scene.cast_rays(np.zeros(3), np.array([[0.0, 0.0, 1.0]]), threads=THREADS)
        return scene

    def prepare(self, rays, settings):
        return rays["origins"], rays["directions"]

    def cast(self, scene, prepared, settings):
        hits = scene.cast_rays(prepared[0], prepared[1], threads=THREADS)
        return {"t": hits.t, "object": hits.object, "primitive": hits.primitive,
                "uv": hits.uv, "normal": hits.normal}

    def hits(self, outputs, rays):
        return outputs["t"].reshape(-1), outputs["primitive"].reshape(-1).astype(np.int64)

    def contains(self, scene, prepared, settings):
        return scene.contains(prepared, 0, threads=THREADS)
