"""Property-based tests (Hypothesis): the queries agree with each other on random small
scenes and rays, for any leading shape, broadcast of origins, and float32 or float64.

Coordinates are small multiples of 1/4, so rays often pass exactly through edges,
vertices and tangent points: the cases where implementations go wrong."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes

import raycast

quarter = st.integers(-12, 12).map(lambda k: k / 4)
point = st.tuples(quarter, quarter, quarter)
nonzero = point.filter(lambda p: any(p))

sphere = st.tuples(st.just("sphere"), point, st.integers(1, 8).map(lambda k: k / 4))
plane = st.tuples(st.just("plane"), point, nonzero)
triangle = st.tuples(st.just("triangle"), point, point, point)
mesh = st.integers(3, 6).flatmap(
    lambda n: st.tuples(st.just("mesh"), st.lists(point, min_size=n, max_size=n),
                        st.lists(st.tuples(*[st.integers(0, n - 1)] * 3), min_size=0, max_size=6)))
scenes = st.lists(st.one_of(sphere, plane, triangle, mesh), min_size=0, max_size=5)
rays = st.lists(st.tuples(point, nonzero), min_size=1, max_size=20)

common = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def build(objects):
    scene = raycast.Scene()
    for kind, *data in objects:
        if kind == "mesh":
            vertices, faces = data
            scene.add_mesh(np.array(vertices, dtype=float), np.array(faces, dtype=np.int64).reshape(-1, 3))
        else:
            getattr(scene, f"add_{kind}")(*data)
    return scene


def on_triangle_edge(uv):
    u, v = uv[..., 0], uv[..., 1]
    return (u == 0) | (v == 0) | (np.abs(1 - u - v) <= 1e-12)


@common
@given(objects=scenes, ray_list=rays, t_min=st.sampled_from([0.0, 0.5, -1.0]), t_max=st.sampled_from([np.inf, 2.0]))
def test_queries_agree(objects, ray_list, t_min, t_max):
    scene = build(objects)
    origins = np.array([r[0] for r in ray_list], dtype=float)
    directions = np.array([r[1] for r in ray_list], dtype=float)
    hits = scene.cast_rays(origins, directions, t_min=t_min, t_max=t_max)
    occluded = scene.occluded(origins, directions, t_min=t_min, t_max=t_max)
    counts = scene.count_intersections(origins, directions, t_min=t_min, t_max=t_max)
    lists = scene.list_intersections(origins, directions, t_min=t_min, t_max=t_max)

    hit = hits.t < np.inf
    np.testing.assert_array_equal(occluded, hit)
    np.testing.assert_array_equal(lists.counts(), counts)
    assert np.all((hits.t[hit] >= t_min) & (hits.t[hit] <= t_max))
    # A hit is counted, unless it lies exactly on a triangle's edge: there the first-hit
    # test is inclusive and the crossing rule may give the crossing to a neighbour.
    kinds = np.array([scene.object_type(int(k)) if k >= 0 else "" for k in hits.object])
    triangle_hit = np.isin(kinds, ["triangle", "mesh"])
    uncounted = hit & (counts == 0)
    assert np.all(uncounted <= (triangle_hit & on_triangle_edge(hits.uv)))
    for k in range(len(ray_list)):
        t = lists.t[lists.offsets[k]:lists.offsets[k + 1]]
        assert np.all(np.diff(t) >= 0)
        assert np.all((t >= t_min) & (t <= t_max))
        if hit[k] and counts[k] > 0 and not on_triangle_edge(hits.uv[k]):
            # The first crossing is the first hit (the same surface, the same place).
            np.testing.assert_allclose(t[0], hits.t[k], rtol=1e-9, atol=1e-12)


@common
@given(objects=scenes, shape=array_shapes(min_dims=1, max_dims=3, max_side=4), data=st.data())
def test_leading_shapes_and_broadcast_origins(objects, shape, data):
    scene = build(objects)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    directions = rng.integers(-8, 9, shape + (3,)) / 4
    directions[np.all(directions == 0, axis=-1)] = [0, 0, 1]
    origin = rng.integers(-8, 9, 3) / 4
    shaped = scene.cast_rays(origin, directions)
    flat = scene.cast_rays(np.tile(origin, (directions.size // 3, 1)), directions.reshape(-1, 3))
    assert shaped.t.shape == shape and shaped.normal.shape == shape + (3,) and shaped.uv.shape == shape + (2,)
    for field in ("t", "object", "primitive", "uv", "normal"):
        np.testing.assert_array_equal(getattr(shaped, field).reshape(-1, *getattr(flat, field).shape[1:]),
                                      getattr(flat, field))
    # An origin per row of the last axis broadcasts too.
    row_origins = rng.integers(-8, 9, (shape[-1], 3)) / 4
    broadcast = scene.count_intersections(row_origins, directions)
    full = scene.count_intersections(np.broadcast_to(row_origins, shape + (3,)).copy(), directions)
    np.testing.assert_array_equal(broadcast, full)


@common
@given(objects=scenes, ray_list=rays)
def test_float32_rays_are_their_float64_values(objects, ray_list):
    scene = build(objects)
    origins = np.array([r[0] for r in ray_list], dtype=np.float32)
    directions = np.array([r[1] for r in ray_list], dtype=np.float32)
    single = scene.cast_rays(origins, directions)
    double = scene.cast_rays(origins.astype(np.float64), directions.astype(np.float64))
    np.testing.assert_array_equal(single.t, double.t)
    np.testing.assert_array_equal(single.object, double.object)
    np.testing.assert_array_equal(scene.count_intersections(origins, directions),
                                  scene.count_intersections(origins.astype(np.float64), directions.astype(np.float64)))
