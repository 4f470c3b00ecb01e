"""raycast-batch --ray on a real local Ray cluster (2 CPUs on 127.0.0.1, started here and
stopped after): outputs equal to the local run and to `raycast render`, a worker killed with
SIGKILL mid-run, a bad scene beside a good one, one scene load per worker."""

import json
import os
import pathlib
import signal
import subprocess
import time

import pytest

from batch_helpers import BATCH, assert_same_tree, camera_fields, make_scenes, render_orbit, run_batch, write_manifest

# Ray advertises the machine's address even when told 127.0.0.1 unless multi-node clusters are
# off; with them off every part of the cluster is on the loopback address. Ray reads this when
# it is imported, so it is set first (for this process and the batches it starts).
LOOPBACK = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
os.environ.update(LOOPBACK)
ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'raycast[ray]')")


@pytest.fixture(scope="module")
def cluster():
    """A two-CPU Ray cluster on 127.0.0.1 for this module; yields (address, environment)."""
    ray.init(address="local", num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1",
             log_to_driver=False)
    address = ray.get_runtime_context().gcs_address
    assert address.startswith("127.0.0.1:"), address
    yield address, {**os.environ, **LOOPBACK}
    ray.shutdown()


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    # A denser torus (about 20 000 triangles) so that the kill test's views take a while.
    return make_scenes(tmp_path_factory.mktemp("ray-scenes"), major=200, minor=50)


def task_processes():
    """Pids of Ray workers running a batch task now (Ray titles them ray::render_task)."""
    pids = []
    for entry in pathlib.Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if (entry / "cmdline").read_bytes().startswith(b"ray::render_task"):
                    pids.append(int(entry.name))
            except OSError:
                pass
    return pids


def test_ray_batch_equals_local_run_and_the_command(tmp_path, cluster, scenes, raycast_cli):
    address, env = cluster
    jobs = [{"scene": str(scenes["shapes"]), "views": {"orbit": 100}, "width": 32, "height": 18, "output": "shapes"},
            {"scene": str(scenes["mesh"]), "views": {"orbit": 100}, "width": 32, "height": 18, "output": "mesh"},
            {"scene": str(scenes["mesh"]), "views": [camera_fields((1, 2, 3), (-0.3, -0.6, -1))], "width": 32,
             "height": 18, "output": "listed", "format": "npy"}]
    code, summary, err = run_batch(write_manifest(tmp_path / "ray.json", jobs), "--ray", address, "--chunk", "10",
                                   env=env)
    assert code == 0, err
    assert summary["runner"] == "ray" and summary["rendered"] == 201 and summary["failures"] == []
    assert summary["tasks"] == 21 and summary["cluster_cpus"] == 2
    # Each worker process loads each scene at most once, however many of its chunks it runs.
    assert summary["scene_loads"] <= 2 * len(summary["worker_pids"]) < summary["tasks"]

    local = [{**job, "output": "local-" + job["output"]} for job in jobs]
    code, _, err = run_batch(write_manifest(tmp_path / "local.json", local))
    assert code == 0, err
    for job in jobs:
        assert_same_tree(tmp_path / job["output"], tmp_path / ("local-" + job["output"]))
    render_orbit(raycast_cli, scenes["shapes"], 100, 32, 18, tmp_path / "cli-shapes")
    render_orbit(raycast_cli, scenes["mesh"], 100, 32, 18, tmp_path / "cli-mesh")
    assert assert_same_tree(tmp_path / "shapes", tmp_path / "cli-shapes") == 301
    assert assert_same_tree(tmp_path / "mesh", tmp_path / "cli-mesh") == 301


def test_killed_worker_is_retried(tmp_path, cluster, scenes, raycast_cli):
    address, env = cluster
    jobs = [{"scene": str(scenes["mesh"]), "views": {"orbit": 120}, "width": 320, "height": 180, "output": "a"},
            {"scene": str(scenes["shapes"]), "views": {"orbit": 120}, "width": 320, "height": 180, "output": "b"}]
    manifest = write_manifest(tmp_path / "m.json", jobs)
    process = subprocess.Popen(BATCH + [str(manifest), "--quiet", "--ray", address, "--chunk", "10"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    killed = None
    deadline = time.monotonic() + 120
    while killed is None:
        assert process.poll() is None and time.monotonic() < deadline, "no task was seen running"
        running = task_processes()
        # Kill a worker in the middle of a chunk: once some views are written, not at the start.
        if running and (tmp_path / "a" / "0002" / "normal.png").exists():
            killed = running[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.01)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    summary = json.loads(out)
    assert summary["failures"] == [] and summary["rendered"] == 240
    assert not pathlib.Path(f"/proc/{killed}").exists()
    assert [p for p in tmp_path.rglob(".*tmp-*")] == []
    render_orbit(raycast_cli, scenes["mesh"], 120, 320, 180, tmp_path / "cli-a")
    render_orbit(raycast_cli, scenes["shapes"], 120, 320, 180, tmp_path / "cli-b")
    assert_same_tree(tmp_path / "a", tmp_path / "cli-a")
    assert_same_tree(tmp_path / "b", tmp_path / "cli-b")


def test_bad_scene_on_ray_fails_its_own_job(tmp_path, cluster, scenes):
    address, env = cluster
    (tmp_path / "bad.json").write_text('{"camera": 3, "objects": []}')
    manifest = write_manifest(tmp_path / "m.json", [
        {"scene": "bad.json", "views": {"orbit": 30}, "width": 8, "height": 4, "output": "bad"},
        {"scene": str(scenes["shapes"]), "views": {"orbit": 30}, "width": 8, "height": 4, "output": "good"}])
    code, summary, err = run_batch(manifest, "--ray", address, "--chunk", "5", env=env)
    assert code == 1
    message = f"{tmp_path / 'bad.json'}: camera: must be a JSON object, got 3"
    assert summary["failures"] == [{"job": 0, "scene": str(tmp_path / "bad.json"), "message": message}]
    assert summary["rendered"] == 30
    assert all((tmp_path / "good" / f"{k:04d}" / "depth.png").is_file() for k in range(30))
