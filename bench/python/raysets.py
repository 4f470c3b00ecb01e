"""The benchmark's ray sets and query points, the same arrays for every library.

(a) camera: the viewing rays of a 1920x1080 course camera (raycast.Camera), one eye.
(b) random: origins uniform in the mesh's box grown by half, directions uniform on the
    sphere.
(c) points: points within 1e-7 (relative to their distance from the origin) of the
    surface, with the truth of inside / outside from the construction (see
    `near_surface_points`).
"""

from fractions import Fraction

import numpy as np

# Shewchuk's bound on the rounding error of the float64 orient3d determinant, as a
# multiple of its permanent ("Adaptive Precision Floating-Point Arithmetic", 1997).
_ORIENT3D_ERROR_BOUND = (7.0 + 56.0 * 2.0**-53) * 2.0**-53


def camera_rays(camera, width, height):
    """The (3,) eye and the (height, width, 3) float64 viewing directions of `camera`
    (a raycast.Camera), exactly the course's `viewing_ray` directions."""
    return np.asarray(camera.eye, dtype=np.float64), camera.ray_directions(width, height)


def random_rays(vertices, count, rng):
    """`count` incoherent rays: (count, 3) origins uniform in the mesh's bounding box
    grown by half (a quarter of its size on every side), (count, 3) unit directions
    uniform on the sphere."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    margin = (high - low) / 4
    origins = rng.uniform(low - margin, high + margin, size=(count, 3))
    directions = rng.standard_normal((count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return origins, directions


def _orient3d_signs(a, b, c, p):
    """The exact sign of det[b - a, c - a, p - a] for rows of float64 points: negative
    when p is on the back side of the triangle (a, b, c) (the side its normal
    (b - a) x (c - a) points away from). Float64 with Shewchuk's error bound, exact
    rational arithmetic for the few that the bound cannot decide."""
    ad, bd, cd = a - p, b - p, c - p
    bc = bd[:, 0] * cd[:, 1] - cd[:, 0] * bd[:, 1]
    ca = cd[:, 0] * ad[:, 1] - ad[:, 0] * cd[:, 1]
    ab = ad[:, 0] * bd[:, 1] - bd[:, 0] * ad[:, 1]
    det = ad[:, 2] * bc + bd[:, 2] * ca + cd[:, 2] * ab
    permanent = ((np.abs(bd[:, 0] * cd[:, 1]) + np.abs(cd[:, 0] * bd[:, 1])) * np.abs(ad[:, 2])
                 + (np.abs(cd[:, 0] * ad[:, 1]) + np.abs(ad[:, 0] * cd[:, 1])) * np.abs(bd[:, 2])
                 + (np.abs(ad[:, 0] * bd[:, 1]) + np.abs(bd[:, 0] * ad[:, 1])) * np.abs(cd[:, 2]))
    signs = -np.sign(det)  # det[a-p, b-p, c-p] = -det[b-a, c-a, p-a]
    for i in np.flatnonzero(np.abs(det) <= _ORIENT3D_ERROR_BOUND * permanent):
        rows = [[Fraction(float(x)) - Fraction(float(y)) for x, y in zip(corner[i], p[i])]
                for corner in (a, b, c)]
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = rows
        exact = az * (bx * cy - cx * by) + bz * (cx * ay - ax * cy) + cz * (ax * by - bx * ay)
        signs[i] = -np.sign(float(exact))
    return signs


def _sample_on_triangles(vertices, faces, count, rng):
    """Points q strictly inside area-weighted random triangles (every barycentric
    coordinate at least 0.05), their triangles and unit normals."""
    corners = vertices[faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    areas = np.linalg.norm(normals, axis=1)
    triangles = rng.choice(len(faces), size=count, p=areas / areas.sum())
    split = np.sort(rng.random((count, 2)), axis=1)
    weights = 0.05 + 0.85 * np.stack([split[:, 0], split[:, 1] - split[:, 0], 1 - split[:, 1]], 1)
    q = np.einsum("ij,ijk->ik", weights, corners[triangles])
    return q, triangles, normals[triangles] / areas[triangles, None]


def near_surface_points(vertices, faces, count, rng, truth):
    """`count` float32-representable points (as float64) within about 1e-7 of the
    surface, relative to their distance from the origin, and whether each is inside.

    Each point is p = q + s n, rounded to float32 (so that the float32 libraries get the
    very same point), where q lies inside a random triangle T (barycentric coordinates
    at least 0.05), n is T's unit normal and |s| is at most 1e-7 |q|; the rounding adds
    at most 6e-8 |p|. The truth is the exact side of T's plane on which p lies (back
    side = inside), which `truth` ("star" or "local") certifies as the answer:
    - "star" (the bumpy icospheres): every cone from the origin over a triangle is
      positively oriented and the cones tile space, so the ray from the origin through
      p crosses the surface once, in the triangle whose cone holds p; the check is that
      p lies strictly inside T's cone (so T is that triangle).
    - "local" (any closed, outward, self-intersection-free mesh, here the bunny): the
      segment from p through its foot f on T's plane to the mirror point crosses T
      once and nothing else when f is inside T and every other triangle is farther
      than |p - f| from f; then p and its mirror are on opposite sides, and the back
      side of an outward surface is inside.
    Points that these checks cannot certify, or that lie exactly on T's plane, are
    dropped (their number is returned).

    Returns (points (k, 3) float64, inside (k,) bool, dropped count).
    """
    q, triangles, normals = _sample_on_triangles(vertices, faces, count, rng)
    offset = rng.uniform(-1e-7, 1e-7, size=count) * np.linalg.norm(q, axis=1)
    points = (q + offset[:, None] * normals).astype(np.float32).astype(np.float64)
    a, b, c = (vertices[faces[triangles, k]] for k in range(3))
    side = _orient3d_signs(a, b, c, points)
    certified = side != 0
    if truth == "star":
        cone = np.linalg.solve(np.stack([a, b, c], axis=2), points[:, :, None])[:, :, 0]
        certified &= (cone > 1e-6 * cone.sum(axis=1, keepdims=True)).all(axis=1)
    elif truth == "local":
        certified &= _only_triangle_near_foot(vertices, faces, triangles, points, normals)
    else:
        raise ValueError(f"truth: expected 'star' or 'local', got {truth!r}")
    return points[certified], side[certified] < 0, int(count - certified.sum())


def _point_triangle_distances(p, a, b, c):
    """Distances from rows of points to rows of triangles (the plane when the foot is
    inside, else the nearest edge)."""
    def segment_distance(p, s, e):
        d = e - s
        t = np.clip(np.einsum("ij,ij->i", p - s, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        return np.linalg.norm(p - (s + t[:, None] * d), axis=1)
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    height = np.einsum("ij,ij->i", p - a, n)
    foot = p - height[:, None] * n
    inside = np.ones(len(p), dtype=bool)
    for s, e in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(e - s, foot - s), n) > 0
    edges = np.minimum.reduce([segment_distance(p, a, b), segment_distance(p, b, c),
                               segment_distance(p, c, a)])
    return np.where(inside, np.abs(height), edges)


def _only_triangle_near_foot(vertices, faces, triangles, points, normals):
    """For each point: whether its foot on its triangle's plane lies inside the
    triangle and every other triangle is more than twice the point's height from that
    foot. Other triangles are screened by bounding boxes first, so this is meant for
    small meshes such as the bunny."""
    corners = vertices[faces]
    height = np.einsum("ij,ij->i", points - corners[triangles, 0], normals)
    foot = points - height[:, None] * normals
    reach = 2 * np.abs(height).max() * (1 + 1e-6)
    low, high = corners.min(axis=1) - reach, corners.max(axis=1) + reach
    ok = _point_triangle_distances(foot, *(corners[triangles, k] for k in range(3))) <= 1e-6 * reach
    for t in np.unique(triangles):
        near = np.flatnonzero(((low <= high[t]) & (high >= low[t])).all(axis=1))
        near = near[near != t]
        mine = np.flatnonzero(triangles == t)
        if len(near) == 0 or len(mine) == 0:
            continue
        pairs_p = np.repeat(mine, len(near))
        pairs_t = np.tile(near, len(mine))
        d = _point_triangle_distances(foot[pairs_p], *(corners[pairs_t, k] for k in range(3)))
        far = (d.reshape(len(mine), len(near)) > 2 * np.abs(height[mine])[:, None]).all(axis=1)
        ok[mine] &= far
    return ok
