"""Exact crossing parity on closed meshes: rays exactly through every vertex and edge
midpoint, random rays from inside, and contains() near the surface against the exact
plane test of a convex polyhedron."""

import numpy as np
import pytest

import raycast
from meshes import icosphere, star_prism, torus

MESHES = {"icosphere": icosphere(3), "torus": torus(32, 16), "star": star_prism(7)}


def outward_directions(name, points):
    """Unit directions that leave the mesh at its surface points: away from the centre
    for the star-shaped icosphere and star prism, away from the tube's core circle for
    the torus (whose cross-sections are convex)."""
    if name == "torus":
        core = np.column_stack([points[:, :2], np.zeros(len(points))])
        core /= np.linalg.norm(core, axis=1, keepdims=True)
        directions = points - core
    else:
        directions = points.copy()
    return directions / np.linalg.norm(directions, axis=1, keepdims=True)


def edges(faces):
    pairs = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def one_mesh_scene(vertices, faces):
    scene = raycast.Scene()
    scene.add_mesh(vertices, faces)
    return scene


@pytest.mark.parametrize("name", MESHES)
def test_lines_exactly_through_vertices_and_edge_midpoints(name):
    """Each line passes exactly through a surface point p (a vertex, or an edge's rounded
    midpoint) at t = 0, crossing the surface there towards the inside. Started 0.02
    outside (t_min = -0.02 along the inward direction) the parity must be even; started
    0.02 inside (t_min = -0.02 along the outward direction) odd. A count that
    double-counts or drops the shared vertex or edge at t = 0 breaks the parity."""
    vertices, faces = MESHES[name]
    scene = one_mesh_scene(vertices, faces)
    pairs = edges(faces)
    midpoints = (vertices[pairs[:, 0]] + vertices[pairs[:, 1]]) / 2
    points = np.concatenate([vertices, midpoints])
    outward = outward_directions(name, points)
    from_outside = scene.count_intersections(points, -outward, t_min=-0.02)
    from_inside = scene.count_intersections(points, outward, t_min=-0.02)
    assert np.all(from_outside % 2 == 0), f"{np.count_nonzero(from_outside % 2)} odd counts from outside"
    assert np.all(from_inside % 2 == 1), f"{np.count_nonzero(from_inside % 2 == 0)} even counts from inside"
    assert np.all(from_outside >= 2)
    # The crossing at t = 0 is in each list exactly once.
    lists = scene.list_intersections(points, -outward, t_min=-0.02)
    first = lists.t[lists.offsets[:-1]]
    np.testing.assert_allclose(first, 0.0, atol=1e-12)
    # contains agrees on the start points.
    assert scene.contains(points - 0.02 * outward, 0).all()
    assert not scene.contains(points + 0.02 * outward, 0).any()


def random_inside_points(name, count, rng):
    """Points safely inside each mesh, by its construction."""
    if name == "icosphere":
        directions = rng.normal(size=(count, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        return directions * rng.uniform(0, 0.9, (count, 1))
    if name == "torus":
        angle, around, radius = rng.uniform(0, 2 * np.pi, count), rng.uniform(0, 2 * np.pi, count), rng.uniform(0, 0.3, count)
        ring = 1.0 + radius * np.cos(around)
        return np.stack([ring * np.cos(angle), ring * np.sin(angle), radius * np.sin(around)], axis=-1)
    angle, radius = rng.uniform(0, 2 * np.pi, count), rng.uniform(0, 0.35, count)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), rng.uniform(-0.45, 0.45, count)], axis=-1)


@pytest.mark.parametrize("name", MESHES)
def test_random_rays_from_inside_cross_an_odd_number_of_times(name):
    rng = np.random.default_rng(7)
    vertices, faces = MESHES[name]
    scene = one_mesh_scene(vertices, faces)
    points = random_inside_points(name, 100_000, rng)
    directions = rng.normal(size=(100_000, 3))
    counts = scene.count_intersections(points, directions)
    assert np.all(counts % 2 == 1)
    # Lists hold exactly the counted crossings, sorted along each ray.
    lists = scene.list_intersections(points[:2000], directions[:2000])
    np.testing.assert_array_equal(lists.counts(), counts[:2000])
    for k in range(0, 2000, 97):
        t = lists.t[lists.offsets[k]:lists.offsets[k + 1]]
        assert np.all(np.diff(t) >= 0) and np.all(t >= 0)
    assert np.all(lists.object == 0) and np.all(lists.primitive >= 0)


def test_contains_is_exact_near_the_surface_of_a_convex_polyhedron():
    """10^6 points within 1e-7 of the faces of a convex icosphere, half inside and half
    outside; the truth is the exact plane test (inside iff behind every face plane),
    whose float64 error (~1e-16) is far below the points' 1e-8 .. 1e-7 offsets."""
    rng = np.random.default_rng(2026)
    vertices, faces = icosphere(2)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", normals, a)
    # Convex: every vertex lies on or behind every face plane.
    assert (vertices @ normals.T - offsets).max() < 1e-12

    count = 1_000_000
    face = rng.integers(0, len(faces), count)
    u, v = rng.uniform(0, 1, count), rng.uniform(0, 1, count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    on_face = a[face] + u[:, None] * (b[face] - a[face]) + v[:, None] * (c[face] - a[face])
    distance = rng.uniform(1e-8, 1e-7, count) * rng.choice([-1.0, 1.0], count)
    points = on_face + distance[:, None] * normals[face]

    truth = np.empty(count, dtype=bool)
    for start in range(0, count, 100_000):
        chunk = points[start:start + 100_000]
        truth[start:start + 100_000] = (chunk @ normals.T - offsets).max(axis=1) < 0
    assert 0.3 < truth.mean() < 0.7

    scene = one_mesh_scene(vertices, faces)
    inside = scene.contains(points, 0)
    assert inside.shape == (count,) and inside.dtype == np.bool_
    assert np.count_nonzero(inside != truth) == 0


def test_contains_refuses_a_mesh_that_is_not_closed():
    vertices, faces = icosphere(1)
    scene = raycast.Scene()
    scene.add_mesh(vertices, faces[1:])  # one face missing
    scene.add_sphere([0, 0, 0], 1)
    with pytest.raises(ValueError, match="closed"):
        scene.contains([[0, 0, 0]], 0)
    with pytest.raises(ValueError):
        scene.contains([[0, 0, 0]], 1)  # a sphere is not a mesh
    with pytest.raises(ValueError, match="object: no object 7"):
        scene.contains([[0, 0, 0]], 7)
    with pytest.raises(ValueError, match="points: point 1 has a component that is not finite"):
        scene.contains([[0, 0, 0], [0, np.nan, 0]], 0)
    # The verdict is the object's own and is kept per object: the open mesh is refused
    # again after a closed one is added and asked about (twice, the second time from
    # the remembered check), and the closed one answers alike both times.
    scene.add_mesh(vertices, faces)
    points = [[0, 0, 0], [0.2, 0.1, 0.3], [2, 0, 0]]
    first = scene.contains(points, 2)
    np.testing.assert_array_equal(first, [1, 1, 0])
    np.testing.assert_array_equal(scene.contains(points, 2), first)
    with pytest.raises(ValueError, match="closed"):
        scene.contains([[0, 0, 0]], 0)


def test_contains_with_rays_aimed_at_vertices():
    # contains casts along a fixed direction: points half a unit back along it from each
    # vertex send their ray at that vertex (to within the rounding of the subtraction).
    vertices, faces = icosphere(2)
    scene = one_mesh_scene(vertices, faces)
    from_vertex = vertices - 0.5 * np.array([0.4811252243246881, 0.5988850751645446, 0.6401843996644799])
    truth = np.linalg.norm(from_vertex, axis=1) < 0.9  # well inside the unit icosphere, or well outside it
    clear = (np.linalg.norm(from_vertex, axis=1) < 0.9) | (np.linalg.norm(from_vertex, axis=1) > 1.05)
    np.testing.assert_array_equal(scene.contains(from_vertex[clear], 0), truth[clear])


def test_contains_on_an_stl_mesh_agrees_with_parity_along_other_directions(seed_scenes):
    """The course bunny with every corner its own vertex, as STL lists it, is closed
    once its vertices are matched by position. For points off the surface the exact
    parity is the same along any direction, so contains (one fixed direction) must
    agree with the parity of count_intersections along two others."""
    rng = np.random.default_rng(9)
    shared, shared_faces = raycast.load_mesh(seed_scenes / "data" / "bunny.stl")
    vertices = shared[shared_faces].reshape(-1, 3)  # unwelded: vertex 3k + c is corner c of face k
    faces = np.arange(len(vertices), dtype=np.int32).reshape(-1, 3)
    scene = one_mesh_scene(vertices, faces)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    points = rng.uniform(low, high, (20_000, 3))
    inside = scene.contains(points, 0)
    assert 0.05 < inside.mean() < 0.95
    for direction in ([0.3, -0.9, 0.2], [-0.6, 0.1, -0.75]):
        parity = scene.count_intersections(points, np.broadcast_to(direction, points.shape)) % 2 == 1
        np.testing.assert_array_equal(inside, parity)
