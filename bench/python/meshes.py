"""The benchmark's meshes: the course bunny and closed, bumpy icospheres made with numpy.

Every vertex coordinate is a float32 value (held as float64), so the float32 libraries
and raycast see exactly the same surface: no library is judged on a rounding of the
mesh that the others did not get.
"""

import numpy as np

# The course bunny, read from the shared seed scenes (never copied into the repository).
BUNNY_STL = "seed-scenes/data/bunny.stl"
# Its course scene, for the camera (the scene's planes are left out: a mesh is compared).
BUNNY_SCENE = "seed-scenes/data/bunny.json"

# The twelve vertices and twenty outward faces of the regular icosahedron.
_PHI = (1.0 + 5.0**0.5) / 2.0
_ICOSAHEDRON_VERTICES = np.array(
    [[-1, _PHI, 0], [1, _PHI, 0], [-1, -_PHI, 0], [1, -_PHI, 0],
     [0, -1, _PHI], [0, 1, _PHI], [0, -1, -_PHI], [0, 1, -_PHI],
     [_PHI, 0, -1], [_PHI, 0, 1], [-_PHI, 0, -1], [-_PHI, 0, 1]], dtype=np.float64)
_ICOSAHEDRON_FACES = np.array(
    [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
     [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
     [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
     [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)


def _subdivide(vertices, faces):
    """Splits every triangle into four at its edge midpoints (shared midpoints, one per
    edge), projected onto the unit sphere."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges.sort(axis=1)
    unique_keys, edge_of = np.unique(edges[:, 0] * len(vertices) + edges[:, 1], return_inverse=True)
    edge_of = edge_of.reshape(3, -1).T + len(vertices)
    midpoints = (vertices[unique_keys // len(vertices)] + vertices[unique_keys % len(vertices)]) / 2
    midpoints /= np.linalg.norm(midpoints, axis=1, keepdims=True)
    a, b, c = faces.T
    ab, bc, ca = edge_of.T
    new_faces = np.stack([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                          np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)], 1)
    return np.concatenate([vertices, midpoints]), new_faces.reshape(-1, 3)


def make_bumpy_icosphere(levels):
    """A closed, star-shaped mesh of 20 * 4**levels triangles: the subdivided
    icosahedron on the unit sphere, each vertex moved along its own direction to the
    radius 1 + 0.1 sin(7x + 1) sin(6y + 2) sin(5z + 3), then rounded to float32.

    Returns (vertices float64 (n, 3), faces int32 (m, 3)), outward winding. Because every
    vertex only moves along its own direction, the cones from the origin over the
    triangles still tile space, so each ray from the origin crosses the surface exactly
    once: `near_surface_points` relies on this for its truth (it checks the orientation
    of every cone after the float32 rounding).
    """
    vertices = _ICOSAHEDRON_VERTICES / np.linalg.norm(_ICOSAHEDRON_VERTICES, axis=1, keepdims=True)
    faces = _ICOSAHEDRON_FACES
    for _ in range(levels):
        vertices, faces = _subdivide(vertices, faces)
    x, y, z = vertices.T
    radius = 1.0 + 0.1 * np.sin(7 * x + 1) * np.sin(6 * y + 2) * np.sin(5 * z + 3)
    vertices = (vertices * radius[:, None]).astype(np.float32).astype(np.float64)
    faces = faces.astype(np.int32)
    cone_orientation = np.einsum("ij,ij->i", vertices[faces[:, 0]],
                                 np.cross(vertices[faces[:, 1]], vertices[faces[:, 2]]))
    if not (cone_orientation > 1e-12).all():
        raise RuntimeError("bumpy icosphere: a triangle's cone from the origin is not positively oriented")
    return vertices, faces


def merge_duplicate_vertices(vertices, faces):
    """Joins vertices with identical coordinates (an STL stores each triangle's corners
    apart), so that shared edges are shared by index; the geometry is unchanged."""
    unique, index = np.unique(vertices, axis=0, return_inverse=True)
    return unique, index.reshape(-1)[faces].astype(np.int32)


def check_closed_outward(vertices, faces, name):
    """Raises unless every edge is shared by exactly two triangles of opposite
    orientation and the enclosed volume is positive (outward winding)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).astype(np.int64)
    forward = edges[:, 0] * len(vertices) + edges[:, 1]
    backward = edges[:, 1] * len(vertices) + edges[:, 0]
    if len(np.unique(forward)) != len(forward) or not np.array_equal(np.sort(forward), np.sort(backward)):
        raise RuntimeError(f"{name}: the mesh is not closed and consistently oriented")
    corners = vertices[faces]
    volume = np.einsum("ij,ij->", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])) / 6
    if not volume > 0:
        raise RuntimeError(f"{name}: the mesh's winding is not outward (volume {volume})")
