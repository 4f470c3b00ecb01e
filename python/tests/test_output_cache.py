"""The cache of freed output arrays: a reused block never aliases a live array, the
answers are the same with the cache on and off, and the limit is kept."""

import gc

import numpy as np
import pytest

import raycast
from meshes import icosphere


@pytest.fixture
def scene():
    s = raycast.Scene()
    s.add_mesh(*icosphere(3))
    s.add_plane([0, 0, -2], [0, 0, 1])
    return s


@pytest.fixture(autouse=True)
def default_limit():
    limit = raycast.get_output_cache_limit()
    yield
    raycast.set_output_cache_limit(limit)


def rays(seed, count=300_000):
    rng = np.random.default_rng(seed)
    return rng.uniform(-2, 2, (count, 3)), rng.normal(size=(count, 3))


def fields(hits):
    return [hits.t, hits.object, hits.primitive, hits.uv, hits.normal]


def test_live_results_are_never_reused(scene):
    first_rays, second_rays = rays(1), rays(2)
    first = scene.cast_rays(*first_rays)
    kept = [a.copy() for a in fields(first)]
    # Free some outputs so that the cache has blocks of these sizes to hand out.
    scene.cast_rays(*second_rays)
    gc.collect()
    second = scene.cast_rays(*second_rays)
    for before, now in zip(kept, fields(first)):
        np.testing.assert_array_equal(before, now)  # the live arrays kept their values
    for a in fields(first):
        for b in fields(second):
            assert not np.shares_memory(a, b)


def test_freed_outputs_are_reused_and_the_answers_do_not_change(scene):
    origins, directions = rays(3)
    raycast.set_output_cache_limit(0)
    fresh = [a.copy() for a in fields(scene.cast_rays(origins, directions))]
    assert raycast.output_cache_bytes() == 0
    raycast.set_output_cache_limit(512 << 20)
    scene.cast_rays(origins, directions)  # dropped at once: its big outputs go to the cache
    gc.collect()
    cached = raycast.output_cache_bytes()
    big_outputs = sum(a.nbytes for a in fresh if a.nbytes >= 1 << 20)
    assert cached >= big_outputs
    reused = scene.cast_rays(origins, directions)
    assert raycast.output_cache_bytes() < cached  # the new outputs came from the cache
    for want, got in zip(fresh, fields(reused)):
        np.testing.assert_array_equal(want, got)
    # Every query's outputs come from the same place.
    np.testing.assert_array_equal(scene.occluded(origins, directions), np.isfinite(fresh[0]))


def test_a_request_the_cache_cannot_serve_releases_as_much_first(scene):
    origins, directions = rays(5)
    scene.cast_rays(origins, directions)
    gc.collect()
    cached = raycast.output_cache_bytes()
    assert cached > 0
    # Half the rays: no cached block fits within a quarter of a request, so each new big
    # output first sends back at least its own size of cached blocks.
    smaller = scene.cast_rays(origins[:150_000], directions[:150_000])
    taken = sum(a.nbytes for a in fields(smaller) if a.nbytes >= 1 << 20)
    assert taken > 0
    assert raycast.output_cache_bytes() <= max(0, cached - taken)


def test_the_limit_is_kept(scene):
    origins, directions = rays(4)
    raycast.set_output_cache_limit(4 << 20)
    for _ in range(3):
        scene.cast_rays(origins, directions)
    gc.collect()
    assert raycast.output_cache_bytes() <= 4 << 20
    raycast.set_output_cache_limit(0)
    assert raycast.output_cache_bytes() == 0
    assert raycast.get_output_cache_limit() == 0
    with pytest.raises(TypeError):
        raycast.set_output_cache_limit(-1)
