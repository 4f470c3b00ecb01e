"""Mitsuba 3, the llvm_ad_rgb variant (Dr.Jit's LLVM backend, Embree inside), through
Scene.ray_intersect_preliminary.

Dr.Jit evaluates lazily and asynchronously: a call is timed until its results are in
numpy (`.numpy()` waits for the kernel); `dr.eval` alone would return first."""

import drjit as dr
import mitsuba as mi
import numpy as np

from .base import THREADS, Backend

mi.set_variant("llvm_ad_rgb")
dr.set_thread_count(THREADS)


class Mitsuba(Backend):
    name = "Mitsuba 3"
    # `coherent` is the documented hint for camera rays; a camera's single eye can be
    # one broadcast literal instead of an array.
    variants = {
        "camera": [{"coherent": True, "eye": True}, {"coherent": True, "eye": False},
                   {"coherent": False, "eye": True}],
        "random": [{"coherent": False, "eye": False}, {"coherent": True, "eye": False}],
    }

    def build(self, vertices, faces):
        mesh = mi.Mesh("mesh", vertex_count=len(vertices), face_count=len(faces),
                       has_vertex_normals=False, has_vertex_texcoords=False)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(vertices.astype(np.float32).ravel())
        params["faces"] = mi.UInt(faces.astype(np.uint32).ravel())
        params.update()
        scene = mi.load_dict({"type": "scene", "mesh": mesh})
        dr.eval(scene.ray_intersect_preliminary(mi.Ray3f(mi.Point3f(0, 0, 0), mi.Vector3f(0, 0, 1))).t)
        dr.sync_thread()
        return scene

    def prepare(self, rays, settings):
        directions = [np.ascontiguousarray(c, dtype=np.float32) for c in rays["directions"].reshape(-1, 3).T]
        if settings["eye"] and rays["origins"].shape == (3,):
            origins = [float(c) for c in rays["origins"].astype(np.float32)]
        else:
            origins = np.broadcast_to(rays["origins"], (len(directions[0]), 3))
            origins = [np.ascontiguousarray(c, dtype=np.float32) for c in origins.T]
        return origins, directions

    def cast(self, scene, prepared, settings):
        origins, directions = prepared
        ray = mi.Ray3f(mi.Point3f(*origins), mi.Vector3f(*directions))
        hit = scene.ray_intersect_preliminary(ray, coherent=settings["coherent"])
        dr.eval(hit.t, hit.prim_index, hit.prim_uv)
        return {"t": hit.t.numpy(), "prim_index": hit.prim_index.numpy(), "prim_uv": hit.prim_uv.numpy()}

    def hits(self, outputs, rays):
        t = outputs["t"].astype(np.float64)
        t[~(t < np.finfo(np.float32).max)] = np.inf
        triangle = np.where(np.isfinite(t), outputs["prim_index"].astype(np.int64), -1)
        return t, triangle
