"""Scene.cast_rays against an independent numpy ray caster, and bit for bit against
the C++ exact path (first_hit, through accelerator="exhaustive")."""

import numpy as np
import pytest

import raycast
from conftest import course_scene_names
from meshes import icosphere, star_prism, torus
from reference import first_hits


def random_scene(rng):
    """A few spheres, triangles, a plane and a small mesh in the cube [-2, 2]^3."""
    objects = []
    for _ in range(3):
        objects.append(("sphere", rng.uniform(-2, 2, 3), rng.uniform(0.2, 0.8)))
    for _ in range(4):
        objects.append(("triangle", *rng.uniform(-2, 2, (3, 3))))
    objects.append(("plane", rng.uniform(-2, 2, 3), rng.normal(size=3)))
    vertices = rng.uniform(-2, 2, (12, 3))
    faces = rng.integers(0, 12, (15, 3))
    objects.append(("mesh", vertices, faces))
    rng.shuffle(objects)
    return objects


def build(objects):
    scene = raycast.Scene()
    for kind, *data in objects:
        index = getattr(scene, f"add_{kind}")(*data)
        assert index == len(scene) - 1
    return scene


def random_rays(rng, count):
    origins = rng.uniform(-4, 4, (count, 3))
    targets = rng.uniform(-2, 2, (count, 3))
    return origins, targets - origins


def ulps(a, b):
    """Distance in units in the last place between finite float64 arrays of one sign."""
    return np.abs(a.view(np.int64) - b.view(np.int64))


@pytest.mark.parametrize("seed", range(8))
def test_agrees_with_independent_implementation(seed):
    rng = np.random.default_rng(seed)
    objects = random_scene(rng)
    origins, directions = random_rays(rng, 4000)
    hits = build(objects).cast_rays(origins, directions)
    t, obj, prim, normal = first_hits(objects, origins, directions)
    truth_t, truth_object, _, truth_normal = first_hits(objects, origins, directions, dtype=np.longdouble)

    # Every ray: the same object and primitive as the float64 reference and the
    # extended-precision one.
    np.testing.assert_array_equal(hits.object, obj)
    np.testing.assert_array_equal(hits.primitive, prim)
    np.testing.assert_array_equal(hits.object, truth_object)
    hit = obj >= 0
    assert hit.sum() > 1000, "the scene should be hit by many rays"
    # t: typically within an ulp of the extended-precision value. Grazing rays and origins
    # next to a surface are ill-conditioned for any float64 formula (Moller-Trumbore's
    # error there is of the same size), so the bound for every ray is relative.
    truth_t = truth_t.astype(np.float64)
    assert np.median(ulps(hits.t[hit], truth_t[hit])) <= 1
    assert np.percentile(ulps(hits.t[hit], truth_t[hit]), 99) <= 64
    np.testing.assert_allclose(hits.t[hit], truth_t[hit], rtol=1e-11, atol=0)
    np.testing.assert_allclose(hits.t[hit], t[hit], rtol=1e-11, atol=0)
    np.testing.assert_allclose(hits.normal[hit], truth_normal[hit].astype(np.float64), rtol=0, atol=1e-13)
    np.testing.assert_allclose(hits.normal[hit], normal[hit], rtol=0, atol=1e-12)
    assert np.all(np.isinf(hits.t[~hit])) and np.all(hits.primitive[~hit] == -1)
    assert np.all(hits.normal[~hit] == 0)


def test_t_range_is_inclusive_and_respected():
    rng = np.random.default_rng(11)
    objects = random_scene(rng)
    scene = build(objects)
    origins, directions = random_rays(rng, 3000)
    full = scene.cast_rays(origins, directions)
    hit = full.object >= 0
    # t_max at exactly the hit's t keeps it; just below drops it (or finds nothing nearer).
    exact = scene.cast_rays(origins, directions, t_max=np.where(hit, full.t, np.inf))
    np.testing.assert_array_equal(exact.t, full.t)
    below = scene.cast_rays(origins, directions, t_max=np.where(hit, np.nextafter(full.t, 0), np.inf))
    assert np.all(np.isinf(below.t[hit]))
    # t_min past the first hit finds what the reference finds from there.
    t_min = np.where(hit, full.t * 1.01, 0.0)
    later = scene.cast_rays(origins, directions, t_min=t_min)
    t, obj, prim, _ = first_hits(objects, origins, directions, t_min=t_min)
    np.testing.assert_array_equal(later.object, obj)
    np.testing.assert_array_equal(later.primitive, prim)


def test_uv_are_barycentrics_of_the_hit_point():
    rng = np.random.default_rng(5)
    vertices, faces = icosphere(2)
    scene = raycast.Scene()
    scene.add_mesh(vertices, faces)
    origins, directions = random_rays(rng, 2000)
    hits = scene.cast_rays(origins, directions)
    hit = hits.object >= 0
    a, b, c = (vertices[faces[hits.primitive[hit], k]] for k in range(3))
    u, v = hits.uv[hit, 0], hits.uv[hit, 1]
    point = (1 - u - v)[:, None] * a + u[:, None] * b + v[:, None] * c
    expected = origins[hit] + hits.t[hit, None] * directions[hit]
    np.testing.assert_allclose(point, expected, atol=1e-12)
    assert np.all(u >= -1e-15) and np.all(v >= -1e-15) and np.all(u + v <= 1 + 1e-15)


def bits(array):
    return np.ascontiguousarray(array).view(np.uint64)


def assert_bit_identical(a, b):
    np.testing.assert_array_equal(a.object, b.object)
    np.testing.assert_array_equal(a.primitive, b.primitive)
    np.testing.assert_array_equal(bits(a.t), bits(b.t))
    np.testing.assert_array_equal(bits(a.normal), bits(b.normal))
    np.testing.assert_array_equal(bits(a.uv), bits(b.uv))


@pytest.mark.parametrize("name", course_scene_names())
def test_course_viewing_rays_equal_exact_path_bit_for_bit(seed_scenes, name):
    scene = raycast.load_scene(seed_scenes / "data" / f"{name}.json")
    directions = scene.camera.ray_directions(320, 180)
    fast = scene.cast_rays(scene.camera.eye, directions, t_min=1.0)
    exact = scene.cast_rays(scene.camera.eye, directions, t_min=1.0, accelerator="exhaustive")
    assert fast.t.shape == (180, 320)
    assert_bit_identical(fast, exact)


@pytest.mark.parametrize("mesh", [icosphere(3), torus(), star_prism()], ids=["icosphere", "torus", "star"])
def test_generated_meshes_equal_exact_path_bit_for_bit(mesh):
    rng = np.random.default_rng(3)
    scene = raycast.Scene()
    scene.add_mesh(*mesh)
    scene.add_sphere([0.2, 0.1, 0.0], 0.3)
    scene.add_plane([0, 0, -0.9], [0, 0.1, 1])
    origins, directions = random_rays(rng, 20000)
    # Incoherent rays (one walk each) and rays from one origin (sixteen-ray bundles).
    assert_bit_identical(scene.cast_rays(origins, directions),
                         scene.cast_rays(origins, directions, accelerator="exhaustive"))
    eye = np.array([0.3, -3.0, 0.4])
    assert_bit_identical(scene.cast_rays(eye, directions), scene.cast_rays(eye, directions, accelerator="exhaustive"))


def test_ties_go_to_the_lower_object_and_triangle():
    a, b, c = [0, 0, 0], [1, 0, 0], [0, 1, 0]
    scene = raycast.Scene()
    scene.add_triangle(a, b, c)
    scene.add_triangle(a, b, c)
    scene.add_mesh(np.array([a, b, c]), np.array([[0, 1, 2], [0, 1, 2]]))
    hits = scene.cast_rays([0.2, 0.2, 1.0], [[0, 0, -1]])
    assert hits.object[0] == 0
    mesh_only = raycast.Scene()
    mesh_only.add_mesh(np.array([a, b, c]), np.array([[0, 1, 2], [0, 1, 2]]))
    hits = mesh_only.cast_rays([0.2, 0.2, 1.0], [[0, 0, -1]])
    assert hits.primitive[0] == 0 and hits.t[0] == 1.0


def test_unnormalised_viewing_directions_keep_the_image_plane_cull():
    # A sphere between the eye and the image plane (t < 1) is culled by t_min = 1 only
    # because the viewing directions are not normalised.
    camera = raycast.Camera([0, 0, 5], [0, 0, -1], [0, 1, 0], 3, 1, 1)
    scene = raycast.Scene()
    scene.add_sphere([0, 0, 4], 0.5)  # 1 unit in front of the eye, inside the focal distance
    scene.add_sphere([0, 0, 0], 1.0)
    directions = camera.ray_directions(9, 9)
    assert np.allclose(np.linalg.norm(directions[4, 4]), 3)
    hits = scene.cast_rays(camera.eye, directions, t_min=1.0)
    assert hits.object[4, 4] == 1


def test_empty_scene_and_empty_mesh_miss_everything():
    scene = raycast.Scene()
    hits = scene.cast_rays([0, 0, 0], np.eye(3))
    assert np.all(hits.object == -1) and np.all(np.isinf(hits.t))
    scene.add_mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32))
    hits = scene.cast_rays([0, 0, 0], np.eye(3))
    assert np.all(hits.object == -1)
    images = scene.render(16, 9)
    assert not images["id"].any() and not images["depth"].any() and not images["normal"].any()
