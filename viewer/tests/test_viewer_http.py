"""`raycast view` over plain HTTP on 127.0.0.1: frames equal `raycast render`, the probe equals an
independent computation, bad requests get 4xx and the server stays up, files outside the
viewer are never served, the scene file is watched. Every loop is bounded in count and time."""

import json
import socket
import subprocess
import threading
import time

import pytest

import viewer_reference as reference
from viewer_support import (camera_query, copy_course_scene, course_scene, default_scene, raycast_cli, render_error,
                            render_ppm, start_viewer, wait_for)


def frame_path(camera, width, height, pass_name="id", client="test", seq=1):
    return f"/api/frame?{camera_query(camera, width, height)}&pass={pass_name}&client={client}&seq={seq}"


def scene_camera(path):
    return json.loads(path.read_text())["camera"]


def raw_request(port, data, read=True, timeout=10):
    """Sends bytes as they are (no client-side normalisation of the path); the response bytes."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as connection:
        connection.sendall(data)
        if not read:
            return b""
        chunks = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                chunk = connection.recv(65536)
            except (ConnectionResetError, socket.timeout):
                break
            if not chunk:
                break
            chunks.append(chunk)
            if complete(b"".join(chunks)):
                break
        return b"".join(chunks)


def complete(response):
    """Whether response holds a whole HTTP response (headers and Content-Length bytes of body)."""
    head, separator, body = response.partition(b"\r\n\r\n")
    if not separator:
        return False
    for line in head.split(b"\r\n")[1:]:
        name, _, value = line.partition(b":")
        if name.strip().lower() == b"content-length":
            return len(body) >= int(value)
    return True


def status_of(response):
    return int(response.split(b" ", 2)[1]) if response.startswith(b"HTTP/1.1 ") else None


@pytest.mark.parametrize("scene_name", ["bunny.json", "two-spheres-and-plane.json"])
def test_frames_equal_raycast_render(start_viewer, tmp_path, scene_name):
    scene = course_scene(scene_name)
    viewer = start_viewer(scene)
    expected = render_ppm(scene, 320, 180, tmp_path)
    for pass_name in ("id", "depth", "normal"):
        status, headers, body = viewer.get(frame_path(scene_camera(scene), 320, 180, pass_name))
        assert status == 200
        width, height, channels, pixels = expected[pass_name]
        assert (int(headers["X-Raycast-Width"]), int(headers["X-Raycast-Height"])) == (width, height)
        assert int(headers["X-Raycast-Channels"]) == channels
        assert body == pixels, f"{pass_name} frame differs from raycast render"


def test_probe_equals_an_independent_first_hit(start_viewer):
    scenes = [course_scene("bunny.json"), course_scene("two-spheres-and-plane.json")]
    checked = {"soup": 0, "sphere": 0, "plane": 0}
    for scene in scenes:
        viewer = start_viewer(scene)
        camera = scene_camera(scene)
        width, height = 64, 36
        for row in range(2, height, 5):
            for col in range(3, width, 6):
                status, _, body = viewer.get(f"/api/probe?{camera_query(camera, width, height)}&row={row}&col={col}")
                assert status == 200
                probe = json.loads(body)
                expected = reference.first_hit(scene, row, col, width, height)
                if expected is None:
                    assert probe["hit"] is False
                    continue
                if expected["margin"] < 1e-6:
                    continue  # a ray this close to a triangle edge may fairly go either way
                assert probe["hit"] is True
                assert (probe["object"], probe["type"], probe["triangle"]) == (
                    expected["object"], expected["type"], expected["triangle"]), (row, col)
                assert probe["t"] == pytest.approx(expected["t"], rel=1e-9), (row, col)
                point = [camera["eye"][k] + probe["t"] * d for k, d in
                         enumerate(reference.viewing_ray(camera, row, col, width, height)[1])]
                assert probe["point"] == pytest.approx(point, rel=1e-9, abs=1e-12)
                assert sum(n * n for n in probe["normal"]) == pytest.approx(1.0, rel=1e-12)
                checked[expected["type"]] += 1
    assert all(count >= 5 for count in checked.values()), checked


def test_probe_object_matches_the_id_image(start_viewer, tmp_path):
    scene = course_scene("bunny.json")
    viewer = start_viewer(scene)
    width, height, _, pixels = render_ppm(scene, 160, 90, tmp_path)["id"]
    colours = {}
    for row in range(0, height, 9):
        for col in range(0, width, 8):
            status, _, body = viewer.get(f"/api/probe?{camera_query(scene_camera(scene), width, height)}"
                                         f"&row={row}&col={col}")
            assert status == 200
            probe = json.loads(body)
            colour = pixels[3 * (row * width + col): 3 * (row * width + col) + 3]
            if not probe["hit"]:
                assert colour == b"\0\0\0"
                continue
            colours.setdefault(probe["object"], set()).add(colour)
    assert len(colours) >= 4 and all(len(seen) == 1 for seen in colours.values()), colours
    assert len({next(iter(seen)) for seen in colours.values()}) == len(colours)


TRAVERSALS = [
    b"/../../../../etc/passwd",
    b"/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
    b"/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
    b"/..%2f..%2f..%2fetc%2fpasswd",
    b"/%252e%252e/etc/passwd",
    b"//etc/passwd",
    b"/etc/passwd",
    b"/api/../../etc/passwd",
    b"/viewer.js/../../../../etc/passwd",
    b"/assets/viewer.js",
    b"/bunny.stl",
    b"/bunny.json",
    b"/api/scene/../bunny.stl",
    b"http://127.0.0.1/etc/passwd",
    b"/%00/etc/passwd",
    b"\\..\\..\\etc\\passwd",
]


@pytest.mark.parametrize("target", TRAVERSALS)
def test_path_traversal_gets_4xx_and_no_file(start_viewer, target):
    scene = course_scene("bunny.json")
    viewer = start_viewer(scene)
    response = raw_request(viewer.port, b"GET " + target + b" HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n"
                           b"Connection: close\r\n\r\n" % viewer.port)
    assert status_of(response) is not None and 400 <= status_of(response) < 500, response[:200]
    assert b"root:" not in response
    assert b"solid" not in response and (scene.parent / "bunny.stl").read_bytes()[84:200] not in response
    assert viewer.alive()


def test_only_the_page_and_the_endpoints_are_served(start_viewer):
    viewer = start_viewer(course_scene("bunny.json"))
    for path, kind in [("/", "text/html"), ("/viewer.js", "text/javascript"), ("/camera.js", "text/javascript"),
                       ("/viewer.css", "text/css"), ("/api/status", "application/json"),
                       ("/api/scene", "application/json")]:
        status, headers, _ = viewer.get(path)
        assert status == 200 and headers["Content-Type"] == kind, path
        assert headers["X-Content-Type-Options"] == "nosniff"
    assert json.loads(viewer.get("/api/scene")[2]) == json.loads(course_scene("bunny.json").read_text())
    assert viewer.get("/index.html")[0] == 404
    assert viewer.get("/favicon.ico")[0] == 404


def test_requests_naming_another_host_are_refused(start_viewer):
    viewer = start_viewer(course_scene("bunny.json"))
    assert viewer.get("/", headers={"Host": "attacker.example:80"})[0] == 403
    assert viewer.get("/api/status", headers={"Host": f"localhost:{viewer.port}"})[0] == 200


def good_params():
    return {"eye": "0,0,2", "look": "0,0,-1", "up": "0,1,0", "focal_length": "1", "plane_width": "1.7777777778",
            "plane_height": "1", "width": "64", "height": "36", "pass": "id", "client": "c", "seq": "1"}


BAD_FRAME_PARAMS = [
    ("eye", "0,0", "eye: expected three comma-separated numbers"),
    ("eye", "0,0,2,4", "eye: expected three comma-separated numbers"),
    ("eye", "0,nan,2", "eye: must be finite"),
    ("eye", "0,inf,2", "eye: must be finite"),
    ("eye", "0,1e400,2", "eye: expected a number"),
    ("eye", "0,2e60,2", "eye: must be finite and at most 1e60"),
    ("eye", "0,0x10,2", "eye: expected a number"),
    ("eye", "0, 0,2", "eye: expected a number"),
    ("eye", "", "eye: expected three"),
    ("look", "0,0,0", "look: must not be zero"),
    ("up", "0,0,-2", "up: must not be parallel to look"),
    ("up", "0,0,0", "up: must not be zero"),
    ("focal_length", "0", "focal_length: must be a positive number"),
    ("focal_length", "-1", "focal_length: must be a positive number"),
    ("plane_width", "1e-70", "plane_width: must be a positive number"),
    ("plane_height", "abc", "plane_height: expected a number"),
    ("width", "0", "width: must be in [1, 65536]"),
    ("width", "-5", "width: must be in [1, 65536]"),
    ("width", "12.5", "width: expected an integer"),
    ("width", "99999999999999999999", "width: expected an integer"),
    ("height", "65537", "height: must be in [1, 65536]"),
    ("pass", "color", "pass: must be id, depth or normal"),
    ("pass", "", "pass: must be id, depth or normal"),
    ("client", "", "client: must be 1 to 32 characters"),
    ("client", "a/b", "client: only letters"),
    ("client", "x" * 33, "client: must be 1 to 32 characters"),
    ("seq", "-1", "seq: must be in"),
    ("seq", "one", "seq: expected an integer"),
    ("eye", "1" * 300, "eye: longer than 200 characters"),
]


@pytest.mark.parametrize("name,value,message", BAD_FRAME_PARAMS)
def test_bad_frame_parameters_get_400_with_a_message(start_viewer, name, value, message):
    from urllib.parse import urlencode
    viewer = start_viewer(course_scene("bunny.json"))
    params = good_params()
    params[name] = value
    status, _, body = viewer.get("/api/frame?" + urlencode(params))
    assert status == 400
    assert message in body.decode(), body
    assert viewer.alive()


def test_missing_repeated_and_unknown_parameters_get_400(start_viewer):
    from urllib.parse import urlencode
    viewer = start_viewer(course_scene("bunny.json"))
    params = good_params()
    assert viewer.get("/api/frame?" + urlencode(params))[0] == 200
    for name in params:
        partial = {k: v for k, v in params.items() if k != name}
        status, _, body = viewer.get("/api/frame?" + urlencode(partial))
        assert status == 400 and f"{name}: missing" in body.decode()
    status, _, body = viewer.get("/api/frame?" + urlencode(params) + "&pass=depth")
    assert status == 400 and b"pass: given 2 times" in body
    status, _, body = viewer.get("/api/frame?" + urlencode(params) + "&file=/etc/passwd")
    assert status == 400 and b"'file': unknown parameter" in body
    status, _, body = viewer.get("/api/status?x=1")
    assert status == 400 and b"unknown parameter" in body
    probe = {k: v for k, v in params.items() if k not in ("pass", "client", "seq")}
    for row, col, message in [("36", "0", "row: must be in [0, 35]"), ("0", "64", "col: must be in [0, 63]"),
                              ("-1", "0", "row: must be in"), ("0", "x", "col: expected an integer")]:
        status, _, body = viewer.get("/api/probe?" + urlencode({**probe, "row": row, "col": col}))
        assert status == 400 and message in body.decode(), body
    assert viewer.alive()


def test_max_pixels_is_the_request_limit(start_viewer):
    from urllib.parse import urlencode
    viewer = start_viewer(course_scene("bunny.json"), "--max-pixels", "10000", "-W", "100", "-H", "100")
    params = good_params()
    params.update(width="100", height="100")
    assert viewer.get("/api/frame?" + urlencode(params))[0] == 200
    params.update(width="101")
    status, _, body = viewer.get("/api/frame?" + urlencode(params))
    assert status == 400 and b"10100 pixels exceeds the limit of 10000" in body


def test_oversized_and_malformed_requests(start_viewer):
    viewer = start_viewer(course_scene("bunny.json"))
    port = viewer.port
    host = b"Host: 127.0.0.1:%d\r\nConnection: close\r\n" % port
    cases = {
        "long target": b"GET /api/frame?eye=" + b"1" * 20000 + b" HTTP/1.1\r\n" + host + b"\r\n",
        "huge header": b"GET / HTTP/1.1\r\n" + host + b"X-Big: " + b"a" * 20000 + b"\r\n\r\n",
        "many headers": b"GET / HTTP/1.1\r\n" + host + b"".join(b"X-%d: 1\r\n" % k for k in range(200)) + b"\r\n",
        "garbage": b"\x00\x01\x02 hello\r\n\r\n",
        "no version": b"GET /\r\n\r\n",
        "unknown method": b"BREW / HTTP/1.1\r\n" + host + b"\r\n",
        "post with body": b"POST /api/frame HTTP/1.1\r\n" + host + b"Content-Length: 5000000\r\n\r\n" + b"x" * 65536,
        "bad percent": b"GET /api/frame?eye=%zz%%&look=%G0 HTTP/1.1\r\n" + host + b"\r\n",
        "bad content length": b"GET / HTTP/1.1\r\n" + host + b"Content-Length: -7\r\n\r\n",
    }
    for name, data in cases.items():
        try:
            response = raw_request(port, data)
        except (BrokenPipeError, ConnectionResetError):
            response = b""
        code = status_of(response)
        # The server answers 4xx, or closes a connection it cannot parse at all; it never serves.
        assert code is None or 400 <= code < 500, (name, response[:200])
        assert viewer.alive(), name


def test_eight_concurrent_clients(start_viewer, tmp_path):
    scene = course_scene("bunny.json")
    viewer = start_viewer(scene)
    expected = render_ppm(scene, 160, 90, tmp_path)
    results, errors = [], []

    def client(number):
        try:
            for k in range(6):
                pass_name = ("id", "depth", "normal")[(number + k) % 3]
                status, _, body = viewer.get(frame_path(scene_camera(scene), 160, 90, pass_name,
                                                        client=f"c{number}", seq=k + 1), timeout=60)
                results.append((status, body == expected[pass_name][3]))
        except Exception as failure:  # reported below, with the others
            errors.append(repr(failure))

    threads = [threading.Thread(target=client, args=(n,)) for n in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert not errors and not any(thread.is_alive() for thread in threads), errors
    assert results == [(200, True)] * 48


def test_a_client_that_disconnects_mid_frame(start_viewer, tmp_path):
    scene = default_scene()
    viewer = start_viewer(scene)
    camera = scene_camera(scene)
    request = (b"GET " + frame_path(camera, 1920, 1080, "normal", seq=1).encode() +
               b" HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n\r\n" % viewer.port)
    for _ in range(3):
        raw_request(viewer.port, request, read=False)  # gone before the frame is rendered
    with socket.create_connection(("127.0.0.1", viewer.port), timeout=10) as connection:
        connection.sendall(request)
        assert connection.recv(1000).startswith(b"HTTP/1.1 200")  # gone in the middle of the body
    expected = render_ppm(scene, 320, 180, tmp_path)["id"][3]
    status, _, body = viewer.get(frame_path(camera, 320, 180, "id", client="after", seq=1))
    assert status == 200 and body == expected


def test_stale_cameras_are_dropped(start_viewer):
    scene = course_scene("bunny.json")
    viewer = start_viewer(scene)
    camera = scene_camera(scene)
    assert viewer.get(frame_path(camera, 64, 36, client="page", seq=10))[0] == 200
    status, headers, body = viewer.get(frame_path(camera, 64, 36, client="page", seq=9))
    assert status == 204 and headers["X-Raycast-Stale"] == "1" and body == b""
    assert viewer.get(frame_path(camera, 64, 36, client="other", seq=9))[0] == 200
    assert viewer.get(frame_path(camera, 64, 36, client="page", seq=10))[0] == 200


def test_while_one_frame_renders_only_the_newest_waiting_camera_is_rendered(start_viewer):
    viewer = start_viewer(default_scene())
    camera = scene_camera(default_scene())
    outcomes = {}

    def ask(seq, width, height, delay):
        time.sleep(delay)
        outcomes[seq] = viewer.get(frame_path(camera, width, height, "normal", client="burst", seq=seq),
                                   timeout=60)[0]

    # The largest frame allowed (3840x2160) keeps the renderer busy while seq 2..5 wait;
    # seq 6 arrives last.
    threads = [threading.Thread(target=ask, args=(1, 3840, 2160, 0))]
    threads += [threading.Thread(target=ask, args=(seq, 64, 36, 0.02)) for seq in range(2, 6)]
    threads += [threading.Thread(target=ask, args=(6, 64, 36, 0.06))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert outcomes[1] == 200 and outcomes[6] == 200
    assert set(outcomes.values()) <= {200, 204}
    # Any of 2..5 still waiting when 6 came is dropped rather than rendered.
    assert list(outcomes.values()).count(204) >= 1, outcomes


def test_editing_the_scene_file_reloads_within_a_second(start_viewer, tmp_path):
    scene = copy_course_scene("two-spheres-and-plane.json", tmp_path)
    viewer = start_viewer(scene)
    status = lambda: json.loads(viewer.get("/api/status")[2])
    assert status()["version"] == 1 and status()["error"] == ""
    text = json.loads(scene.read_text())
    text["objects"][0]["radius"] = 0.75
    scene.write_text(json.dumps(text))
    waited = wait_for(lambda: status()["version"] == 2, timeout=5)
    assert waited is not None and waited < 1.0, waited
    expected = render_ppm(scene, 160, 90, tmp_path)["id"][3]
    assert viewer.get(frame_path(text["camera"], 160, 90))[2] == expected

    # A broken edit: the same line as raycast render, the last good scene stays.
    text["objects"][1]["radius"] = -1
    scene.write_text(json.dumps(text))
    waited = wait_for(lambda: status()["error"] != "", timeout=5)
    assert waited is not None and waited < 1.0
    assert status()["error"] == render_error(scene)
    assert "objects[1].radius" in status()["error"] and status()["version"] == 2
    assert viewer.get(frame_path(text["camera"], 160, 90, seq=2))[2] == expected

    scene.write_text("{ not json")
    assert wait_for(lambda: status()["error"] == render_error(scene), timeout=5) is not None
    text["objects"][1]["radius"] = 1.0
    scene.write_text(json.dumps(text))
    assert wait_for(lambda: status()["version"] == 3 and status()["error"] == "", timeout=5) is not None


def test_a_changed_mesh_is_reloaded(start_viewer, tmp_path):
    scene = copy_course_scene("bunny.json", tmp_path)
    viewer = start_viewer(scene)
    status = lambda: json.loads(viewer.get("/api/status")[2])
    mesh = tmp_path / "bunny.stl"
    data = bytearray(mesh.read_bytes())
    data[84 + 12: 84 + 48] = bytes(36)  # the first triangle collapses to a point
    mesh.write_bytes(bytes(data))
    assert wait_for(lambda: status()["version"] == 2, timeout=5) is not None
    mesh.write_bytes(bytes(data[:-10]))  # truncated
    assert wait_for(lambda: status()["error"] != "", timeout=5) is not None
    assert status()["error"] == render_error(scene) and "bunny.stl" in status()["error"]


def test_start_up_errors():
    broken = subprocess.run([str(raycast_cli()), "view", "/nonexistent/scene.json", "--port", "0"],
                            capture_output=True, text=True, timeout=30)
    assert broken.returncode == 1 and broken.stderr.strip() == render_error("/nonexistent/scene.json")
    assert broken.stdout == ""
    scene = str(course_scene("bunny.json"))
    for args, message in [(["-W", "0"], "--width"), (["--port", "70000"], "--port"),
                          (["-W", "5000", "-H", "5000"], "exceeds --max-pixels")]:
        result = subprocess.run([str(raycast_cli()), "view", scene, *args], capture_output=True, text=True,
                                timeout=30)
        assert result.returncode == 2 and message in result.stderr, (args, result.stderr)


def test_host_prints_a_warning(start_viewer):
    process = subprocess.Popen([str(raycast_cli()), "view", str(course_scene("bunny.json")), "--port", "0",
                                "--host", "127.0.0.2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        assert "http://127.0.0.2:" in line
    finally:
        process.send_signal(2)
        _, stderr = process.communicate(timeout=10)
    assert "warning: listening on 127.0.0.2" in stderr
    assert process.returncode == 0
