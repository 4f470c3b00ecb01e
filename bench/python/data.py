"""Each benchmark mesh with its ray sets and query points, made once and cached as .npy
files (the 5M-triangle mesh and the points' truth take a while), so that the fresh
processes that measure memory load exactly the arrays the timed run used."""

import os

import numpy as np
import raycast

import meshes
import raysets

WIDTH, HEIGHT = 1920, 1080
RANDOM_RAYS = 2_000_000
POINTS = 1_000_000

# name -> (how the mesh is made, how the points' truth is certified)
MESHES = {
    "bunny": ("bunny", "local"),
    "330k": (7, "star"),    # 20 * 4**7 = 327,680 triangles
    "5M": (9, "star"),      # 20 * 4**9 = 5,242,880 triangles
}

# A camera for the icospheres (radius 0.9 to 1.1 around the origin): the sphere fills
# most of the 16:9 frame's height.
_SPHERE_CAMERA = dict(eye=[0.6, 0.8, 3.0], look=[-0.6, -0.8, -3.0], up=[0.0, 1.0, 0.0],
                      focal_length=1.0, width=16 / 9, height=1.0)

_ARRAYS = ("vertices", "faces", "eye", "camera_directions", "random_origins",
           "random_directions", "points", "inside")


def _make(name, shared_dir, seed):
    source, truth = MESHES[name]
    rng = np.random.default_rng(seed)
    if source == "bunny":
        vertices, faces = raycast.load_mesh(os.path.join(shared_dir, meshes.BUNNY_STL))
        vertices, faces = meshes.merge_duplicate_vertices(np.asarray(vertices, np.float64), faces)
        camera = raycast.load_scene(os.path.join(shared_dir, meshes.BUNNY_SCENE)).camera
    else:
        vertices, faces = meshes.make_bumpy_icosphere(source)
        camera = raycast.Camera(**_SPHERE_CAMERA)
    meshes.check_closed_outward(vertices, faces, name)
    eye, camera_directions = raysets.camera_rays(camera, WIDTH, HEIGHT)
    random_origins, random_directions = raysets.random_rays(vertices, RANDOM_RAYS, rng)
    points, inside, dropped = raysets.near_surface_points(vertices, faces, POINTS, rng, truth)
    if dropped:
        raise RuntimeError(f"{name}: {dropped} query points could not be certified")
    return dict(vertices=vertices, faces=faces, eye=eye, camera_directions=camera_directions,
                random_origins=random_origins, random_directions=random_directions,
                points=points, inside=inside)


def load(name, cache_dir, shared_dir, seed=1):
    """The arrays of mesh `name` (see _ARRAYS), from the cache or made and cached."""
    folder = os.path.join(cache_dir, f"{name}-seed{seed}")
    if not all(os.path.exists(os.path.join(folder, f"{key}.npy")) for key in _ARRAYS):
        arrays = _make(name, shared_dir, seed)
        os.makedirs(folder, exist_ok=True)
        for key in _ARRAYS:
            np.save(os.path.join(folder, f"{key}.npy"), arrays[key])
    return {key: np.load(os.path.join(folder, f"{key}.npy")) for key in _ARRAYS}


def ray_sets(arrays):
    """The two ray sets of a mesh as the backends take them."""
    return {
        "camera": {"origins": arrays["eye"], "directions": arrays["camera_directions"]},
        "random": {"origins": arrays["random_origins"], "directions": arrays["random_directions"]},
    }
