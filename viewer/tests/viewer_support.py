"""Helpers of the viewer's tests and benchmark: the raycast binary, the course scenes, a running
`raycast view`, plain HTTP on 127.0.0.1 and PPM images from `raycast render`."""

import http.client
import os
import pathlib
import select
import shutil
import signal
import subprocess
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
SHARED = pathlib.Path(os.environ.get("RAYCAST_SHARED_DIR", REPO.parent / "shared")) / "seed-scenes"


def raycast_cli():
    """The raycast binary: $RAYCAST_CLI, else build/release/raycast."""
    path = pathlib.Path(os.environ.get("RAYCAST_CLI", REPO / "build" / "release" / "raycast"))
    if not path.is_absolute():
        path = REPO / path
    if not path.exists():
        pytest.skip(f"raycast binary not found at {path} (build it, or set RAYCAST_CLI)")
    return path


def default_scene():
    """The default scene next to the binary (build tree)."""
    path = raycast_cli().parent / "scenes" / "default.json"
    if not path.exists():
        pytest.skip(f"default scene not found at {path} (build the default_scene target)")
    return path


def course_scene(name):
    """A course scene from ../shared, skipped when absent."""
    path = SHARED / "data" / name
    if not path.exists():
        pytest.skip(f"course scenes not found at {SHARED} (set RAYCAST_SHARED_DIR)")
    return path


def copy_course_scene(name, folder):
    """A writable copy of a course scene (and the bunny's mesh) in folder, for edits."""
    source = course_scene(name)
    for item in source.parent.iterdir():
        shutil.copy(item, folder / item.name)
    return folder / name


class Viewer:
    """A `raycast view` process on a free port of 127.0.0.1."""

    def __init__(self, scene, *extra):
        self.process = subprocess.Popen([str(raycast_cli()), "view", str(scene), "--port", "0", *extra],
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self._read_line(timeout=30)
        if "http://127.0.0.1:" not in line:
            self.process.kill()
            raise AssertionError(f"raycast view printed {line!r}, stderr {self.process.stderr.read()!r}")
        self.port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        self.url = f"http://127.0.0.1:{self.port}"

    def _read_line(self, timeout):
        ready, _, _ = select.select([self.process.stdout], [], [], timeout)
        return self.process.stdout.readline() if ready else ""

    def get(self, path, headers=None, timeout=30):
        """(status, headers, body bytes) of a GET on this server."""
        connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            connection.request("GET", path, headers=headers or {})
            response = connection.getresponse()
            return response.status, dict(response.getheaders()), response.read()
        finally:
            connection.close()

    def alive(self):
        """The process runs and answers."""
        return self.process.poll() is None and self.get("/api/status")[0] == 200

    def stop(self):
        """Ctrl-C, as a user stops it; returns the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
                raise AssertionError("raycast view did not stop within 10 s of SIGINT")
        self.process.stdout.close()
        self.process.stderr.close()
        return self.process.returncode


@pytest.fixture
def start_viewer():
    """Starts viewers; each is stopped (and must exit 0) at the end of the test."""
    viewers = []

    def start(scene, *extra):
        viewer = Viewer(scene, *extra)
        viewers.append(viewer)
        return viewer

    yield start
    for viewer in viewers:
        assert viewer.stop() == 0


def camera_query(camera, width, height):
    """The camera part of a frame or probe request, written as the page writes it."""
    vector = lambda v: ",".join(repr(float(x)) for x in v)
    return (f"eye={vector(camera['eye'])}&look={vector(camera['look'])}&up={vector(camera['up'])}"
            f"&focal_length={float(camera['focal_length'])!r}&plane_width={float(camera['width'])!r}"
            f"&plane_height={float(camera['height'])!r}&width={width}&height={height}")


def read_ppm(path):
    """(width, height, channels, bytes) of a binary PPM (P6) or PGM (P5)."""
    data = pathlib.Path(path).read_bytes()
    fields, position = [], 0
    while len(fields) < 4:
        while data[position:position + 1].isspace():
            position += 1
        start = position
        while not data[position:position + 1].isspace():
            position += 1
        fields.append(data[start:position])
    magic, width, height, _ = fields
    channels = {b"P6": 3, b"P5": 1}[magic]
    return int(width), int(height), channels, data[position + 1:]


def render_ppm(scene, width, height, folder):
    """`raycast render` of scene at width x height as PPM: {pass: (w, h, channels, bytes)}."""
    subprocess.run([str(raycast_cli()), "render", str(scene), "-o", str(folder), "-W", str(width), "-H", str(height),
                    "--format", "ppm"], check=True, capture_output=True, timeout=120)
    return {name: read_ppm(folder / f"{name}.ppm") for name in ("id", "depth", "normal")}


def render_error(scene):
    """The one-line error `raycast render` prints for a bad scene."""
    result = subprocess.run([str(raycast_cli()), "render", str(scene), "-o", "/nonexistent-never-written"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, result
    return result.stderr.strip()


def wait_for(condition, timeout, every=0.05):
    """Polls condition until it is true or timeout seconds pass; returns the seconds waited or None."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if condition():
            return time.monotonic() - start
        time.sleep(every)
    return None
