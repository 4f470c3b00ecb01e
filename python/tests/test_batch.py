"""raycast-batch on this machine: outputs equal to `raycast render`, Ctrl-C and resume, a bad
scene beside a good one, and manifest errors."""

import json
import os
import signal
import subprocess
import time

import pytest

import raycast
from batch_helpers import (BATCH, assert_same_tree, camera_fields, make_scenes, render_orbit, run_batch,
                           write_manifest)

W, H = 32, 18


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    return make_scenes(tmp_path_factory.mktemp("scenes"))


def test_local_batch_equals_the_command(tmp_path, scenes, raycast_cli):
    jobs = [{"scene": str(scenes["shapes"]), "views": {"orbit": 100}, "width": W, "height": H, "output": "shapes"},
            {"scene": str(scenes["mesh"]), "views": {"orbit": 100}, "width": W, "height": H, "output": "mesh",
             "passes": ["id", "depth", "normal"]},
            {"scene": str(scenes["mesh"]), "views": {"orbit": 7}, "width": W, "height": H, "output": "mesh-npy",
             "format": "npy"},
            {"scene": str(scenes["mesh"]), "views": {"orbit": 3}, "width": W, "height": H, "output": "mesh-exr",
             "format": "exr", "passes": ["t", "object"]}]
    code, summary, err = run_batch(write_manifest(tmp_path / "manifest.json", jobs))
    assert code == 0, err
    assert summary["views"] == summary["rendered"] == 210 and summary["skipped"] == 0 and summary["failures"] == []
    assert summary["views_per_second"] > 0 and summary["seconds"] > 0

    render_orbit(raycast_cli, scenes["shapes"], 100, W, H, tmp_path / "cli-shapes")
    render_orbit(raycast_cli, scenes["mesh"], 100, W, H, tmp_path / "cli-mesh")
    render_orbit(raycast_cli, scenes["mesh"], 7, W, H, tmp_path / "cli-npy", "npy")
    subprocess.run([str(raycast_cli), "render", str(scenes["mesh"]), "--orbit", "3", "-W", str(W), "-H", str(H),
                    "--format", "exr", "--passes", "t,object", "-o", str(tmp_path / "cli-exr"), "--quiet"], check=True)
    # cameras.json included: the same cameras, written the same way.
    assert assert_same_tree(tmp_path / "shapes", tmp_path / "cli-shapes") == 301
    assert assert_same_tree(tmp_path / "mesh", tmp_path / "cli-mesh") == 301
    assert assert_same_tree(tmp_path / "mesh-npy", tmp_path / "cli-npy") == 7 * 6 + 1
    assert assert_same_tree(tmp_path / "mesh-exr", tmp_path / "cli-exr") == 3 + 1

    # A second run finds everything done.
    code, again, err = run_batch(tmp_path / "manifest.json")
    assert code == 0, err
    assert again["rendered"] == 0 and again["skipped"] == 210


def test_listed_cameras_equal_the_command_with_that_camera(tmp_path, scenes, raycast_cli):
    cameras = [camera_fields((0.1, 0.7, 4.5), (0.05, -0.1, -1), (0.1, 1, 0), 1.7, 1.6, 0.9),
               camera_fields((3.0, 1.0, 3.0), (-0.7, -0.2, -0.7), (0, 1, 0), 2.0, 1.6, 0.9)]
    manifest = write_manifest(tmp_path / "m.json", [
        {"scene": str(scenes["shapes"]), "views": cameras, "width": W, "height": H, "output": "out"}])
    code, summary, err = run_batch(manifest)
    assert code == 0 and summary["rendered"] == 2, err
    for k, camera in enumerate(cameras):
        # The scene camera's plane is 1.6 x 0.9 too, so these options give that very camera.
        vector = lambda v: ",".join(repr(float(x)) for x in v)  # noqa: E731
        subprocess.run([str(raycast_cli), "render", str(scenes["shapes"]), "-W", str(W), "-H", str(H),
                        "--eye", vector(camera["eye"]), "--look", vector(camera["look"]), "--up", vector(camera["up"]),
                        "--focal-length", repr(camera["focal_length"]), "-o", str(tmp_path / f"cli{k}"), "--quiet"],
                       check=True)
        assert assert_same_tree(tmp_path / "out" / f"{k:04d}", tmp_path / f"cli{k}") == 3
    listing = json.loads((tmp_path / "out" / "cameras.json").read_text())
    assert [view["folder"] for view in listing["views"]] == ["0000", "0001"]


def test_interrupted_run_resumes(tmp_path, scenes, raycast_cli):
    # Enough work for Ctrl-C to land mid-run: 2 x 150 views of the mesh at 160 x 90.
    jobs = [{"scene": str(scenes["mesh"]), "views": {"orbit": 150}, "width": 160, "height": 90, "output": "a"},
            {"scene": str(scenes["shapes"]), "views": {"orbit": 150}, "width": 160, "height": 90, "output": "b"}]
    manifest = write_manifest(tmp_path / "m.json", jobs)
    # (SIGINT back to its default in the child: a run started from a shell's background job
    # inherits it ignored, and Python would then keep ignoring it.)
    process = subprocess.Popen(BATCH + [str(manifest), "--quiet", "--workers", "2"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not (tmp_path / "a" / "0010" / "normal.png").exists():
        assert process.poll() is None and time.monotonic() < deadline, "the run ended before it could be stopped"
        time.sleep(0.005)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    first = json.loads(out)
    assert first["interrupted"] and 0 < first["rendered"] < 300
    leftovers = [p for p in tmp_path.rglob(".*tmp-*")]
    assert leftovers == []

    code, second, err = run_batch(manifest)
    assert code == 0, err
    assert second["skipped"] == first["rendered"] and second["rendered"] == 300 - first["rendered"]
    render_orbit(raycast_cli, scenes["mesh"], 150, 160, 90, tmp_path / "cli-a")
    render_orbit(raycast_cli, scenes["shapes"], 150, 160, 90, tmp_path / "cli-b")
    assert_same_tree(tmp_path / "a", tmp_path / "cli-a")
    assert_same_tree(tmp_path / "b", tmp_path / "cli-b")


def test_incomplete_view_is_redone(tmp_path, scenes):
    manifest = write_manifest(tmp_path / "m.json", [
        {"scene": str(scenes["shapes"]), "views": {"orbit": 4}, "width": W, "height": H, "output": "out"}])
    assert run_batch(manifest)[0] == 0
    expected = (tmp_path / "out" / "0002" / "depth.png").read_bytes()
    (tmp_path / "out" / "0002" / "depth.png").unlink()
    (tmp_path / "out" / "0002" / ".id.png.tmp-999999").write_bytes(b"left by a killed run")
    code, summary, err = run_batch(manifest)
    assert code == 0, err
    assert summary["rendered"] == 1 and summary["skipped"] == 3
    assert (tmp_path / "out" / "0002" / "depth.png").read_bytes() == expected
    assert not (tmp_path / "out" / "0002" / ".id.png.tmp-999999").exists()


def test_bad_scene_fails_its_own_job(tmp_path, scenes):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"camera": camera_fields((0, 0, 5), (0, 0, -1)),
                               "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": -1}]}))
    with pytest.raises(raycast.InputError) as expected:
        raycast.load_scene(bad)
    manifest = write_manifest(tmp_path / "m.json", [
        {"scene": "bad.json", "views": {"orbit": 5}, "width": W, "height": H, "output": "bad"},
        {"scene": str(scenes["shapes"]), "views": {"orbit": 5}, "width": W, "height": H, "output": "good"}])
    code, summary, err = run_batch(manifest)
    assert code == 1
    assert summary["failures"] == [{"job": 0, "scene": str(bad), "message": str(expected.value)}]
    assert "\n" not in summary["failures"][0]["message"]
    assert f"jobs[0]: {expected.value}" in err
    assert summary["rendered"] == 5 and summary["jobs"][1]["error"] is None
    assert all((tmp_path / "good" / f"{k:04d}" / "id.png").is_file() for k in range(5))
    assert not (tmp_path / "bad").exists()


GOOD = {"scene": "s.json", "views": {"orbit": 2}, "width": 8, "height": 4, "output": "out"}
CAMERA = camera_fields((0, 0, 5), (0, 0, -1))


@pytest.mark.parametrize("manifest, field, problem", [
    ("{\"jobs\": [", "", "not valid JSON: line 1 column 11"),
    ([GOOD], "", "must be a JSON object {\"jobs\": [...]}"),
    ({}, "jobs", "missing"),
    ({"jobs": []}, "jobs", "must be a non-empty list of jobs"),
    ({"jobs": [GOOD], "extra": 1}, "extra", "unknown field"),
    ({"jobs": ["s.json"]}, "jobs[0]", "must be a JSON object"),
    ({"jobs": [{k: v for k, v in GOOD.items() if k != "scene"}]}, "jobs[0].scene", "missing"),
    ({"jobs": [{k: v for k, v in GOOD.items() if k != "views"}]}, "jobs[0].views", "missing"),
    ({"jobs": [{k: v for k, v in GOOD.items() if k != "output"}]}, "jobs[0].output", "missing"),
    ({"jobs": [{**GOOD, "scene": 3}]}, "jobs[0].scene", "must be a non-empty string, got 3"),
    ({"jobs": [{**GOOD, "width": "32"}]}, "jobs[0].width", "must be a positive whole number, got \"32\""),
    ({"jobs": [{**GOOD, "height": 0}]}, "jobs[0].height", "must be a positive whole number, got 0"),
    ({"jobs": [{**GOOD, "width": True}]}, "jobs[0].width", "must be a positive whole number, got true"),
    ({"jobs": [{**GOOD, "width": 1.5}]}, "jobs[0].width", "must be a positive whole number, got 1.5"),
    ({"jobs": [{**GOOD, "width": 100000, "height": 100000}]}, "jobs[0].width", "100000x100000 exceeds the limit"),
    ({"jobs": [{**GOOD, "views": {"orbit": 0}}]}, "jobs[0].views.orbit", "must be a positive whole number"),
    ({"jobs": [{**GOOD, "views": {"orbit": 20000}}]}, "jobs[0].views.orbit", "must be at most 10000"),
    ({"jobs": [{**GOOD, "views": {"spin": 3}}]}, "jobs[0].views", "must be {\"orbit\": N} or a list of cameras"),
    ({"jobs": [{**GOOD, "views": 3}]}, "jobs[0].views", "must be {\"orbit\": N} or a list of cameras"),
    ({"jobs": [{**GOOD, "views": []}]}, "jobs[0].views", "must list at least one camera"),
    ({"jobs": [{**GOOD, "views": [{k: v for k, v in CAMERA.items() if k != "eye"}]}]}, "jobs[0].views[0].eye",
     "missing"),
    ({"jobs": [{**GOOD, "views": [CAMERA, {**CAMERA, "eye": [0, 0]}]}]}, "jobs[0].views[1].eye",
     "must be an array of 3 numbers"),
    ({"jobs": [{**GOOD, "views": [{**CAMERA, "look": [0, "a", 1]}]}]}, "jobs[0].views[0].look[1]",
     "must be a finite number"),
    ({"jobs": [{**GOOD, "views": [{**CAMERA, "focal_length": -2}]}]}, "jobs[0].views[0].focal_length",
     "must be a positive number"),
    ({"jobs": [{**GOOD, "views": [{**CAMERA, "up": [0, 0, 1]}]}]}, "jobs[0].views[0]", "up: must not be parallel"),
    ({"jobs": [{**GOOD, "views": [{**CAMERA, "type": "orthographic"}]}]}, "jobs[0].views[0].type",
     "unknown camera type"),
    ({"jobs": [{**GOOD, "format": "jpg"}]}, "jobs[0].format", "must be one of png, ppm, npy, exr"),
    ({"jobs": [{**GOOD, "passes": ["id", "t"]}]}, "jobs[0].passes[1]", "must be one of id, depth, normal"),
    ({"jobs": [{**GOOD, "passes": "id"}]}, "jobs[0].passes", "must be a non-empty list of pass names"),
    ({"jobs": [{**GOOD, "passes": ["id", "id"]}]}, "jobs[0].passes", "lists a pass twice"),
    ({"jobs": [{**GOOD, "colour": "red"}]}, "jobs[0].colour", "unknown job field"),
    ({"jobs": [GOOD, {**GOOD, "output": "./out"}]}, "jobs[1].output", "is also the output of jobs[0]"),
])
def test_manifest_errors_are_one_clear_line(tmp_path, manifest, field, problem):
    path = tmp_path / "manifest.json"
    path.write_text(manifest if isinstance(manifest, str) else json.dumps(manifest))
    code, summary, err = run_batch(path)
    assert code == 2 and summary is None
    prefix = f"raycast-batch: {path}: {field}: " if field else f"raycast-batch: {path}: "
    assert err.startswith(prefix + problem) and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_missing_manifest(tmp_path):
    code, _, err = run_batch(tmp_path / "none.json")
    assert code == 2 and err.startswith(f"raycast-batch: {tmp_path / 'none.json'}: cannot read the manifest")


def test_batch_module_does_not_need_ray():
    # Without --ray the tool imports nothing of Ray (it is an optional extra).
    script = "import sys, raycast.batch; sys.exit('ray' in sys.modules)"
    assert subprocess.run([os.sys.executable, "-c", script]).returncode == 0
