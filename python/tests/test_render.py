"""Scene.render against the golden images, the command, and the camera models."""

import subprocess

import numpy as np
import pytest

import raycast
from conftest import course_scene_names


@pytest.mark.parametrize("name", course_scene_names())
def test_render_equals_golden_images(seed_scenes, name):
    scene = raycast.load_scene(seed_scenes / "data" / f"{name}.json")
    images = scene.render(640, 360)
    for image in ("id", "depth", "normal"):
        golden = raycast.read_png(seed_scenes / "expected" / name / f"{image}.png")
        assert images[image].dtype == np.uint8
        np.testing.assert_array_equal(images[image], golden, err_msg=f"{name}/{image}")


def test_render_equals_the_command(tmp_path, raycast_cli):
    subprocess.run([raycast_cli, "render", "-o", tmp_path, "-W", "96", "-H", "54"], check=True, capture_output=True)
    default_scene = raycast_cli.parent / "scenes" / "default.json"
    images = raycast.load_scene(default_scene).render(96, 54)
    for image in ("id", "depth", "normal"):
        np.testing.assert_array_equal(images[image], raycast.read_png(tmp_path / f"{image}.png"))


def test_render_through_another_camera_equals_that_scene(seed_scenes):
    scene = raycast.load_scene(seed_scenes / "data" / "sphere-packing.json")
    camera = raycast.Camera([1, 2, 9], [-0.1, -0.2, -1], [0, 1, 0], 2.5, 1.6, 0.9)
    moved = scene.render(160, 90, camera=camera)
    scene.camera = camera
    np.testing.assert_array_equal(moved["id"], scene.render(160, 90)["id"])
    assert moved["id"].any()


def test_ray_directions_are_the_viewing_rays(seed_scenes):
    scene = raycast.load_scene(seed_scenes / "data" / "bunny.json")
    camera = scene.camera
    directions = camera.ray_directions(64, 36)
    assert directions.shape == (36, 64, 3) and directions.dtype == np.float64
    # The course formula, evaluated independently in numpy.
    j, i = np.meshgrid(np.arange(64), np.arange(36))
    u_s = -camera.width / 2 + (camera.width / 64) * (j + 0.5)
    v_s = camera.height / 2 - (camera.height / 36) * (i + 0.5)
    expected = (-camera.focal_length * camera.w + u_s[..., None] * camera.u + v_s[..., None] * camera.v)
    np.testing.assert_allclose(directions, expected, rtol=0, atol=1e-15)


def test_pinhole_camera_matches_opencv_projection():
    fx, fy, cx, cy, width, height = 500.0, 480.0, 330.5, 235.25, 640, 480
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
    angle = 0.3
    R = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    t = np.array([0.2, -0.1, 4.0])
    world_to_camera = np.eye(4)
    world_to_camera[:3, :3], world_to_camera[:3, 3] = R, t
    camera = raycast.Camera.from_intrinsics(K, world_to_camera, width, height)
    np.testing.assert_allclose(camera.eye, -R.T @ t, atol=1e-14)
    directions = camera.ray_directions(width, height)
    # Each direction projects back onto its own pixel centre, at camera depth 1.
    in_camera = directions @ R.T
    np.testing.assert_allclose(in_camera[..., 2], 1.0, atol=1e-12)
    pixels = in_camera @ K.T
    j, i = np.meshgrid(np.arange(width), np.arange(height))
    np.testing.assert_allclose(pixels[..., 0] / pixels[..., 2], j + 0.5, atol=1e-9)
    np.testing.assert_allclose(pixels[..., 1] / pixels[..., 2], i + 0.5, atol=1e-9)
    # t is the depth along the optical axis: a plane z_cam = 2 is hit at t = 2.
    scene = raycast.Scene()
    axis = R.T @ np.array([0, 0, 1.0])
    scene.add_plane(camera.eye + 2 * axis, axis)
    hits = scene.cast_rays(camera.eye, directions)
    np.testing.assert_allclose(hits.t, 2.0, rtol=1e-12)


@pytest.mark.parametrize("K, message", [
    ([[500, 1, 320], [0, 500, 240], [0, 0, 1]], "skew"),
    ([[-500, 0, 320], [0, 500, 240], [0, 0, 1]], "focal lengths"),
    ([[500, 0, 320], [0, 500, 240], [0, 0, 2]], "K: must be"),
])
def test_pinhole_camera_rejects_bad_intrinsics(K, message):
    with pytest.raises(ValueError, match=message):
        raycast.Camera.from_intrinsics(K, np.eye(4), 640, 480)


def test_pinhole_camera_rejects_a_non_rigid_transform():
    scaled = np.diag([2.0, 1, 1, 1])
    with pytest.raises(ValueError, match="world_to_camera"):
        raycast.Camera.from_intrinsics(np.eye(3), scaled, 4, 4)


def test_camera_pickles_and_repr():
    import pickle

    camera = raycast.Camera([0, 0, 5], [0, 0, -1], [0, 1, 0], 3, 1.7, 1)
    again = pickle.loads(pickle.dumps(camera))
    np.testing.assert_array_equal(again.ray_directions(8, 4), camera.ray_directions(8, 4))
    assert "Camera(eye=[0, 0, 5]" in repr(camera)
