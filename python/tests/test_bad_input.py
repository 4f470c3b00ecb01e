"""Bad input: a ValueError naming the argument and the problem, never a crash or a wrong answer."""

import json

import numpy as np
import pytest

import raycast


@pytest.fixture
def scene():
    scene = raycast.Scene()
    scene.add_sphere([0, 0, 0], 1)
    return scene


@pytest.mark.parametrize("origins, directions, kwargs, message", [
    ([0, 0, 5], np.zeros((10, 4)), {}, r"directions: expected shape \(\.\.\., 3\), got \(10, 4\)"),
    ([0, 0, 5], np.ones(4), {}, r"directions: expected shape \(\.\.\., 3\), got \(4,\)"),
    (np.zeros((5, 3)), np.ones((10, 3)), {}, r"origins: shape \(5, 3\) does not broadcast"),
    ([0, 0, 5, 1], np.ones((10, 3)), {}, r"origins: expected shape"),
    ([0, 0, 5], [[0, 0, np.nan]], {}, r"directions: ray 0 has a component that is not finite"),
    ([0, np.inf, 5], [[0, 0, -1]], {}, r"origins: ray 0 has a component that is not finite"),
    ([0, 0, 5], [[0, 0, -1], [0, 0, 0]], {}, r"directions: ray 1 is the zero vector"),
    ([0, 0, 5], [[0, 0, -1]], {"t_min": 2.0, "t_max": 1.0}, r"t_min: ray 0 exceeds t_max"),
    ([0, 0, 5], [[0, 0, -1]], {"t_min": np.nan}, r"t_min: ray 0 is NaN"),
    ([0, 0, 5], [[0, 0, -1]] * 3, {"t_max": [1.0, 2.0]}, r"t_max: expected a scalar or an array of the rays' shape"),
    ([0, 0, 5], np.array([["a", "b", "c"]]), {}, r"directions: expected a float64 or float32 array"),
    ([0, 0, 5], [[0, 0, -1]], {"threads": 0}, r"threads: expected a positive whole number"),
    ([0, 0, 5], [[0, 0, -1]], {"accelerator": "kd"}, r"accelerator: expected 'bvh' or 'exhaustive'"),
])
def test_cast_rays_rejects(scene, origins, directions, kwargs, message):
    with pytest.raises(ValueError, match=message):
        scene.cast_rays(origins, directions, **kwargs)


def test_open3d_rays_must_have_six_columns(scene):
    with pytest.raises(ValueError, match=r"rays: expected shape \(\.\.\., 6\)"):
        scene.cast_rays(np.zeros((4, 5)))


@pytest.mark.parametrize("call, message", [
    (lambda s: s.add_sphere([0, 0, 0], -1), "radius: must be a positive number"),
    (lambda s: s.add_sphere([0, 0, np.nan], 1), r"center\[2\]: must be a finite number"),
    (lambda s: s.add_sphere([0, 0], 1), r"center: expected 3 numbers, got shape \(2,\)"),
    (lambda s: s.add_plane([0, 0, 0], [0, 0, 0]), "normal: must be a non-zero vector"),
    (lambda s: s.add_triangle([0, 0, 0], [1, 0, 0], [0, 1e61, 0]), r"c\[1\]: must be at most 1e60"),
    (lambda s: s.add_mesh(np.zeros((3, 3)), [[0, 1, 3]]), "faces: row 0 has vertex index 3, out of range for 3 vertices"),
    (lambda s: s.add_mesh(np.zeros((3, 3)), [[0, 1, -1]]), "faces: row 0 has vertex index -1"),
    (lambda s: s.add_mesh(np.zeros((3, 2)), [[0, 1, 2]]), r"vertices: expected shape \(n, 3\)"),
    (lambda s: s.add_mesh(np.zeros((3, 3)), [[0.0, 1.0, 2.0]]), "faces: expected an integer array"),
    (lambda s: s.add_mesh([[0, 0, np.inf]] * 3, [[0, 1, 2]]), "vertices: row 0 has a value that is not finite"),
    (lambda s: s.object_type(5), "object: no object 5"),
    (lambda s: s.render(0, 10), "width, height: must be positive"),
    (lambda s: s.render(10, 10, camera="front"), "camera: expected a raycast.Camera"),
])
def test_scene_rejects(scene, call, message):
    with pytest.raises(ValueError, match=message):
        call(scene)
    assert len(scene) == 1  # nothing was added


@pytest.mark.parametrize("arguments, message", [
    (([0, 0, 5], [0, 0, 0], [0, 1, 0], 1, 1, 1), "look: must be a non-zero vector"),
    (([0, 0, 5], [0, 0, -1], [0, 0, 2], 1, 1, 1), "up: must not be parallel to look"),
    (([0, 0, 5], [0, 0, -1], [0, 1, 0], 0, 1, 1), "focal_length: must be a positive number"),
    (([0, 0, np.nan], [0, 0, -1], [0, 1, 0], 1, 1, 1), r"eye\[2\]: must be a finite number"),
])
def test_camera_rejects(arguments, message):
    with pytest.raises(ValueError, match=message):
        raycast.Camera(*arguments)


def test_bad_scene_file_raises_input_error_with_the_commands_message(tmp_path):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps({"camera": {"type": "perspective", "focal_length": 1, "eye": [0, 0, 0],
                                           "up": [0, 1, 0], "look": [0, 0, -1], "width": 1, "height": 1},
                                "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": -1}]}))
    with pytest.raises(raycast.InputError, match=r"scene\.json: objects\[0\]\.radius: must be a positive number, got -1"):
        raycast.load_scene(path)
    assert issubclass(raycast.InputError, ValueError)


def test_bad_mesh_file_raises_input_error(tmp_path):
    path = tmp_path / "broken.stl"
    path.write_bytes(b"\0" * 80 + (1000).to_bytes(4, "little") + b"\0" * 100)
    with pytest.raises(raycast.InputError, match="broken.stl"):
        raycast.load_mesh(path)
    with pytest.raises(raycast.InputError, match="missing.obj"):
        raycast.load_mesh(tmp_path / "missing.obj")


def test_load_mesh_reads_what_the_command_reads(seed_scenes):
    vertices, faces = raycast.load_mesh(seed_scenes / "data" / "bunny.stl")
    assert vertices.dtype == np.float64 and vertices.shape[1] == 3
    assert faces.dtype == np.int32 and faces.shape == (1000, 3)
    scene = raycast.Scene()
    scene.add_mesh(vertices, faces)
    course = raycast.load_scene(seed_scenes / "data" / "bunny.json")
    rays = course.camera.ray_directions(64, 36)
    mine = scene.cast_rays(course.camera.eye, rays, t_min=1.0)
    theirs = course.cast_rays(course.camera.eye, rays, t_min=1.0)
    on_bunny = theirs.object == 0
    np.testing.assert_array_equal(mine.primitive[on_bunny], theirs.primitive[on_bunny])
