"""An independent float64 ray caster in plain numpy, to check raycast against.

Different formulas from raycast's: Moller-Trumbore for triangles (raycast uses the
watertight test of Woop, Benthin and Wald), the textbook quadratic for spheres, with
the same conventions: the smallest t >= t_min, t <= t_max, ties to the lower object
and then the lower triangle, normals as the objects define them (never flipped).
"""

import numpy as np


def _triangles_first_hit(o, d, a, b, c, t_min):
    """Per ray: the nearest t >= t_min over triangles (k, 3) and the index of the first such triangle."""
    n = len(d)
    best_t = np.full(n, np.inf)
    best_k = np.full(n, -1)
    for k in range(len(a)):
        # The corners in one canonical (lexicographic) order, so that a triangle listed
        # again with its corners in another order gets the same t bits: the tie then
        # goes to the earlier listing, as the tie rule says.
        first, second, third = sorted((a[k], b[k], c[k]), key=lambda corner: tuple(corner))
        e1, e2 = second - first, third - first
        p = np.cross(d, e2)
        det = p @ e1
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = o - first
            u = np.einsum("ij,ij->i", s, p) * inv
            q = np.cross(s, e1)
            v = np.einsum("ij,ij->i", d, q) * inv
            t = (q @ e2) * inv
            inside = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= t_min)
        nearer = inside & (t < best_t)  # strictly: the earlier triangle keeps a tie
        best_t[nearer] = t[nearer]
        best_k[nearer] = k
    return best_t, best_k


def _sphere_first_hit(o, d, center, radius, t_min):
    oc = o - center
    a = np.einsum("ij,ij->i", d, d)
    half_b = np.einsum("ij,ij->i", d, oc)
    c = np.einsum("ij,ij->i", oc, oc) - radius * radius
    disc = half_b * half_b - a * c
    root = np.sqrt(np.maximum(disc, 0))
    near, far = (-half_b - root) / a, (-half_b + root) / a
    t = np.where(near >= t_min, near, far)
    return np.where((disc >= 0) & (t >= t_min), t, np.inf)


def _plane_first_hit(o, d, point, normal, t_min):
    denominator = d @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((point - o) @ normal) / denominator
    return np.where((denominator != 0) & (t >= t_min), t, np.inf)


def first_hits(objects, origins, directions, t_min=0.0, t_max=np.inf, dtype=np.float64):
    """objects: list of ("sphere", center, radius) | ("plane", point, normal) |
    ("triangle", a, b, c) | ("mesh", vertices, faces). Returns t, object, primitive, normal,
    computed in dtype (np.longdouble gives a more precise reference)."""
    float = dtype
    d = np.asarray(directions, float)
    o = np.broadcast_to(np.asarray(origins, float), d.shape).astype(float)
    n = len(d)
    best_t = np.full(n, np.inf, dtype=float)
    best_object = np.full(n, -1)
    best_primitive = np.full(n, -1)
    best_normal = np.zeros((n, 3), dtype=float)
    for index, (kind, *data) in enumerate(objects):
        primitive = np.full(n, -1)
        if kind == "sphere":
            t = _sphere_first_hit(o, d, np.asarray(data[0], float), float(data[1]), t_min)
        elif kind == "plane":
            # The scene stores the plane's unit normal rounded to float64, so that is the plane.
            normal = np.asarray(data[1], np.float64)
            normal = (normal / np.linalg.norm(normal)).astype(float)
            t = _plane_first_hit(o, d, np.asarray(data[0], float), normal, t_min)
        elif kind == "triangle":
            corners = [np.asarray(x, float)[None] for x in data]
            t, _ = _triangles_first_hit(o, d, *corners, t_min)
        else:
            vertices, faces = np.asarray(data[0], float), np.asarray(data[1])
            t, primitive = _triangles_first_hit(o, d, vertices[faces[:, 0]], vertices[faces[:, 1]],
                                                vertices[faces[:, 2]], t_min)
        nearer = t < best_t  # strictly: the earlier object keeps a tie
        best_t[nearer] = t[nearer]
        best_object[nearer] = index
        best_primitive[nearer] = primitive[nearer]
    best_t[best_t > t_max] = np.inf
    best_object[np.isinf(best_t)] = -1
    best_primitive[np.isinf(best_t)] = -1
    for k in np.flatnonzero(best_object >= 0):
        kind, *data = objects[best_object[k]]
        if kind == "sphere":
            normal = (o[k] + best_t[k] * d[k] - np.asarray(data[0], float)) / float(data[1])
        elif kind == "plane":
            normal = np.asarray(data[1], np.float64).astype(float)
        else:
            if kind == "triangle":
                a, b, c = (np.asarray(x, float) for x in data)
            else:
                vertices, faces = np.asarray(data[0], float), np.asarray(data[1])
                a, b, c = vertices[faces[best_primitive[k]]]
            normal = np.cross(b - a, c - a)
        best_normal[k] = normal / np.linalg.norm(normal)
    return best_t, best_object, best_primitive, best_normal
