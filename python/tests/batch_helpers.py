"""Scenes, manifests and comparisons for the raycast-batch tests."""

import filecmp
import json
import os
import pathlib
import subprocess
import sys

import numpy as np

from meshes import torus

# The console script the package installs beside the interpreter.
BATCH = [os.fspath(pathlib.Path(sys.executable).with_name("raycast-batch"))]


def write_obj(path: pathlib.Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def camera_fields(eye, look, up=(0, 1, 0), focal_length=2.0, width=1.6, height=0.9):
    return {"type": "perspective", "eye": list(eye), "look": list(look), "up": list(up),
            "focal_length": focal_length, "width": width, "height": height}


def make_scenes(folder: pathlib.Path, major: int = 24, minor: int = 12) -> dict:
    """Two scenes: spheres, planes and a triangle; and a torus mesh (OBJ) with a sphere."""
    folder.mkdir(parents=True, exist_ok=True)
    shapes = {"camera": camera_fields((0.3, 1.2, 5), (0, -0.2, -1)), "objects": [
        {"type": "sphere", "center": [0, 0, 0], "radius": 1},
        {"type": "sphere", "center": [1.4, 0.3, -0.5], "radius": 0.45},
        {"type": "plane", "point": [0, -1, 0], "normal": [0, 1, 0]},
        {"type": "triangle", "corners": [[-2, -1, -1], [-0.5, -1, -1.5], [-1.2, 1, -1.2]]}]}
    vertices, faces = torus(major, minor)
    write_obj(folder / "torus.obj", vertices, faces)
    mesh = {"camera": camera_fields((0, 2.5, 4), (0, -0.55, -1)), "objects": [
        {"type": "soup", "mesh": "torus.obj"},
        {"type": "sphere", "center": [0, 0, 0], "radius": 0.3}]}
    paths = {"shapes": folder / "shapes.json", "mesh": folder / "mesh.json"}
    paths["shapes"].write_text(json.dumps(shapes))
    paths["mesh"].write_text(json.dumps(mesh))
    return paths


def write_manifest(path: pathlib.Path, jobs: list) -> pathlib.Path:
    path.write_text(json.dumps({"jobs": jobs}, indent=1))
    return path


def run_batch(manifest, *options, env=None, timeout=300):
    """raycast-batch as a user runs it; returns (exit code, summary or None, stderr)."""
    result = subprocess.run(BATCH + [os.fspath(manifest), "--quiet", *options], capture_output=True, text=True,
                            timeout=timeout, env=env)
    try:
        summary = json.loads(result.stdout)
    except json.JSONDecodeError:
        summary = None
    return result.returncode, summary, result.stderr


def render_orbit(cli, scene, count, width, height, output, fmt="png"):
    """`raycast render --orbit` into output, the reference of a batch job."""
    subprocess.run([os.fspath(cli), "render", os.fspath(scene), "--orbit", str(count), "-W", str(width), "-H",
                    str(height), "--format", fmt, "-o", os.fspath(output), "--quiet"], check=True, timeout=300)


def assert_same_tree(actual: pathlib.Path, expected: pathlib.Path) -> int:
    """Every file of both trees present in the other with the same bytes; returns the file count."""
    def files(root):
        return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())
    assert files(actual) == files(expected), f"{actual} and {expected} hold different files"
    for name in files(expected):
        assert filecmp.cmp(actual / name, expected / name, shallow=False), f"{name} differs"
    return len(files(expected))
