"""Threads, Ctrl-C and memory: the same answers on any thread count, a long call that
stops on Ctrl-C, and no copies of C-contiguous float64 rays."""

import json
import subprocess
import sys
import textwrap

import numpy as np

import raycast
from meshes import icosphere, torus


def run_python(code: str) -> dict:
    """Runs code in a fresh interpreter (its peak memory and signals are its own); returns its JSON."""
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300,
                          cwd=__file__.rsplit("/", 1)[0])
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_results_do_not_depend_on_the_thread_count():
    rng = np.random.default_rng(1)
    scene = raycast.Scene()
    scene.add_mesh(*torus(64, 32))
    scene.add_sphere([0, 0, 0], 0.5)
    origins = rng.uniform(-2, 2, (200_000, 3))
    directions = rng.normal(size=(200_000, 3))
    one = scene.cast_rays(origins, directions, threads=1)
    two = scene.cast_rays(origins, directions, threads=2)
    for field in ("t", "object", "primitive", "uv", "normal"):
        np.testing.assert_array_equal(getattr(one, field), getattr(two, field))
    assert raycast.get_threads() == 0
    raycast.set_threads(1)
    try:
        assert raycast.get_threads() == 1
        np.testing.assert_array_equal(scene.cast_rays(origins, directions).t, one.t)
    finally:
        raycast.set_threads(0)


def test_ctrl_c_stops_a_long_call_and_the_process_stays_usable():
    result = run_python("""
        import json, os, signal, threading, time
        # Python keeps SIGINT ignored when it starts with it ignored (as under a shell's
        # background job): this test needs the KeyboardInterrupt a terminal gives.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        import numpy as np
        import raycast
        from meshes import icosphere
        scene = raycast.Scene()
        scene.add_mesh(*icosphere(5))                      # 20,480 triangles
        directions = np.random.default_rng(0).normal(size=(2_000_000, 3))
        # The exhaustive loop over every triangle: minutes of work for these rays.
        sent = []
        def interrupt():
            time.sleep(0.5)
            sent.append(time.perf_counter())
            os.kill(os.getpid(), signal.SIGINT)
        threading.Thread(target=interrupt).start()
        try:
            scene.cast_rays([0, 0, 0], directions, accelerator="exhaustive")
            outcome = "finished"
        except KeyboardInterrupt:
            outcome = "interrupted"
        stopped = time.perf_counter() - sent[0]
        hits = scene.cast_rays([0, 0, 0], directions[:1000])
        print(json.dumps({"outcome": outcome, "stopped_after_s": stopped, "usable": bool((hits.object == 0).all())}))
    """)
    assert result["outcome"] == "interrupted"
    assert result["stopped_after_s"] < 2.0, result   # within about a second (noisy shared machine)
    assert result["usable"]


def test_c_contiguous_float64_rays_are_not_copied():
    result = run_python("""
        import json
        import numpy as np
        import raycast
        from meshes import icosphere

        def peak_mb():
            with open("/proc/self/status") as status:
                return next(int(line.split()[1]) for line in status if line.startswith("VmHWM")) / 1024

        scene = raycast.Scene()
        scene.add_mesh(*icosphere(3))
        count = 2_000_000
        directions = np.random.default_rng(0).normal(size=(count, 3))
        origins = np.random.default_rng(1).normal(size=(count, 3))
        scene.cast_rays(origins[:16], directions[:16])  # builds the BVH before the measurement
        before = peak_mb()
        hits = scene.cast_rays(origins, directions)
        grown = peak_mb() - before
        outputs = sum(a.nbytes for a in (hits.t, hits.object, hits.primitive, hits.uv, hits.normal)) / 2**20
        inputs = (origins.nbytes + directions.nbytes) / 2**20
        print(json.dumps({"grown_mb": grown, "outputs_mb": outputs, "inputs_mb": inputs}))
    """)
    # Inputs are read in place: the peak grows by the outputs alone (plus a little slack).
    assert result["grown_mb"] <= 1.1 * result["outputs_mb"], result
    assert result["outputs_mb"] > 100


def test_broadcast_origin_and_leading_shapes_change_nothing():
    rng = np.random.default_rng(4)
    scene = raycast.Scene()
    scene.add_mesh(*icosphere(2))
    directions = rng.normal(size=(6, 7, 3))
    eye = np.array([0.1, 0.2, 3.0])
    shaped = scene.cast_rays(eye, directions)
    flat = scene.cast_rays(np.tile(eye, (42, 1)), directions.reshape(42, 3))
    assert shaped.t.shape == (6, 7) and shaped.uv.shape == (6, 7, 2) and shaped.normal.shape == (6, 7, 3)
    np.testing.assert_array_equal(shaped.t.reshape(42), flat.t)
    np.testing.assert_array_equal(shaped.primitive.reshape(42), flat.primitive)
    # Open3D's layout: one (..., 6) array.
    rays = np.concatenate([np.broadcast_to(eye, (6, 7, 3)), directions], axis=-1)
    np.testing.assert_array_equal(scene.cast_rays(rays).t, shaped.t)
    # float32 rays are the float64 rays of their values.
    single = directions.astype(np.float32)
    np.testing.assert_array_equal(scene.cast_rays(eye.astype(np.float32), single).t,
                                  scene.cast_rays(eye.astype(np.float32).astype(np.float64), single.astype(np.float64)).t)
