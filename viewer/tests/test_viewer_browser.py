"""The viewer in real headless Chromium (Debian's), driven by Playwright: the first frame equals
`raycast render`, dragging, panning and the wheel move the camera and bring new frames, passes
and resolutions switch, the probe shows the exact hit, scene edits re-render, a broken scene
shows its error, saving writes the scene with the page's camera; and the browser console stays
free of errors throughout."""

import json

import pytest

import viewer_reference as reference
from viewer_browser import as_rgb, canvas_rgb, launch, wait_for_full_frame
from viewer_support import (camera_query, copy_course_scene, course_scene, default_scene, render_error, render_ppm,
                            start_viewer)

playwright_api = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed in this Python")


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as playwright:
        chromium = launch(playwright)
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser):
    """A page whose console errors and uncaught exceptions fail the test."""
    context = browser.new_context(viewport={"width": 1400, "height": 900}, accept_downloads=True)
    page = context.new_page()
    problems = []
    page.on("console", lambda message: problems.append(message.text) if message.type == "error" else None)
    page.on("pageerror", lambda error: problems.append(str(error)))
    yield page
    context.close()
    assert problems == [], f"browser console errors: {problems}"


def open_viewer(page, viewer):
    page.goto(viewer.url + "/")
    return wait_for_full_frame(page)


def drag(page, dx, dy, button="left", steps=10, modifiers=()):
    box = page.locator("#view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    for key in modifiers:
        page.keyboard.down(key)
    page.mouse.down(button=button)
    for k in range(1, steps + 1):
        page.mouse.move(x + dx * k / steps, y + dy * k / steps)
    page.mouse.up(button=button)
    for key in modifiers:
        page.keyboard.up(key)


def server_frame(viewer, camera, width, height, pass_name):
    status, _, body = viewer.get(f"/api/frame?{camera_query(camera, width, height)}&pass={pass_name}"
                                 f"&client=pytest&seq=1")
    assert status == 200
    return body if pass_name != "depth" else bytes(b for grey in body for b in (grey, grey, grey))


@pytest.mark.parametrize("scene_kind", ["default", "bunny"])
def test_first_frame_equals_raycast_render(start_viewer, page, tmp_path, scene_kind):
    scene = default_scene() if scene_kind == "default" else course_scene("bunny.json")
    viewer = start_viewer(scene)
    state = open_viewer(page, viewer)
    assert state["last_frame"]["seq"] >= 1 and state["pass"] == "id"
    expected = render_ppm(scene, 640, 360, tmp_path)["id"]
    width, height, pixels = canvas_rgb(page)
    assert (width, height) == (640, 360)
    assert pixels == as_rgb(expected), "the first frame differs from raycast render"


def test_drag_pan_and_wheel_move_the_camera_and_bring_new_frames(start_viewer, page, tmp_path):
    scene = course_scene("bunny.json")
    viewer = start_viewer(scene)
    state = open_viewer(page, viewer)
    first_camera, first_pixels = state["camera"], canvas_rgb(page)[2]

    drag(page, 120, 40)
    state = wait_for_full_frame(page, after=state["full_frames"])
    assert state["camera"]["eye"] != first_camera["eye"]
    assert state["frames"] > state["full_frames"], "no lower-resolution frame while dragging"
    orbited = canvas_rgb(page)[2]
    assert orbited != first_pixels
    assert orbited == server_frame(viewer, state["camera"], 640, 360, "id")

    before = state["camera"]
    drag(page, 60, -30, button="right")
    state = wait_for_full_frame(page, after=state["full_frames"])
    assert state["camera"]["eye"] != before["eye"]
    direction = lambda c: reference.normalize(c["look"])
    assert direction(state["camera"]) == pytest.approx(direction(before), abs=1e-12), "a pan turned the camera"
    assert canvas_rgb(page)[2] == server_frame(viewer, state["camera"], 640, 360, "id")

    before = state["camera"]
    page.mouse.wheel(0, 300)
    state = wait_for_full_frame(page, after=state["full_frames"])
    pivot = state["pivot"]
    distance = lambda c: sum((a - b) ** 2 for a, b in zip(c["eye"], pivot)) ** 0.5
    assert distance(state["camera"]) > distance(before) * 1.1, "the wheel did not dolly out"
    assert canvas_rgb(page)[2] == server_frame(viewer, state["camera"], 640, 360, "id")

    page.keyboard.press("r")
    state = wait_for_full_frame(page, after=state["full_frames"])
    assert state["camera"] == first_camera
    assert canvas_rgb(page)[2] == first_pixels


def test_switching_passes_and_resolution(start_viewer, page, tmp_path):
    scene = course_scene("bunny.json")
    viewer = start_viewer(scene)
    state = open_viewer(page, viewer)
    expected = render_ppm(scene, 640, 360, tmp_path)
    for action, pass_name in [("key:2", "depth"), ("button:normal", "normal"), ("key:i", "id"), ("key:n", "normal")]:
        kind, value = action.split(":")
        if kind == "key":
            page.keyboard.press(value)
        else:
            page.click(f"#passes button[data-pass={value}]")
        state = wait_for_full_frame(page, after=state["full_frames"])
        assert state["pass"] == pass_name and state["last_frame"]["pass"] == pass_name
        assert page.locator(f"#passes button[data-pass={pass_name}]").get_attribute("class") == "active"
        assert canvas_rgb(page)[2] == as_rgb(expected[pass_name]), pass_name
    small = render_ppm(scene, 320, 180, tmp_path)
    page.select_option("#resolution", "320x180")
    state = wait_for_full_frame(page, after=state["full_frames"])
    width, height, pixels = canvas_rgb(page)
    assert (width, height) == (320, 180) and pixels == as_rgb(small["normal"])
    options = page.eval_on_selector_all("#resolution option", "options => options.map(o => o.value)")
    assert options[0] == "320x180" and options[-1] == "1920x1080"


def test_the_probe_shows_the_exact_hit(start_viewer, page):
    scene = course_scene("bunny.json")
    viewer = start_viewer(scene)
    open_viewer(page, viewer)
    box = page.locator("#view").bounding_box()
    checked = set()
    for row, col in [(180, 320), (150, 300), (200, 330), (100, 330), (300, 100), (20, 600), (180, 40)]:
        expected = reference.first_hit(scene, row, col, 640, 360)
        assert expected is not None and expected["margin"] > 1e-6
        page.mouse.move(box["x"] + (col + 0.5) * box["width"] / 640, box["y"] + (row + 0.5) * box["height"] / 360)
        page.wait_for_function("text => document.getElementById('probe-pixel').textContent === text",
                               arg=f"row {row}, col {col}", timeout=10000)
        text = lambda name: page.locator(f"#probe-{name}").text_content()
        assert int(text("object")) == expected["object"]
        assert text("type") == expected["type"]
        assert int(text("triangle")) == expected["triangle"]
        assert float(text("t")) == pytest.approx(expected["t"], rel=1e-9)
        probe = json.loads(viewer.get(f"/api/probe?{camera_query(json.loads(scene.read_text())['camera'], 640, 360)}"
                                      f"&row={row}&col={col}")[2])
        assert float(text("t")) == probe["t"], "the page does not show t bit for bit"
        assert text("normal") == "(" + ", ".join(repr(float(n)).removesuffix(".0") if float(n).is_integer()
                                                 else repr(n) for n in probe["normal"]) + ")"
        checked.add(expected["type"])
    assert checked == {"soup", "plane"}


def test_editing_the_scene_updates_the_view_and_a_broken_scene_shows_its_error(start_viewer, page, tmp_path):
    scene = copy_course_scene("two-spheres-and-plane.json", tmp_path)
    viewer = start_viewer(scene)
    state = open_viewer(page, viewer)
    text = json.loads(scene.read_text())
    text["objects"][0]["center"] = [0.2, 0.1, 0]
    scene.write_text(json.dumps(text, indent=1))
    state = wait_for_full_frame(page, after=state["full_frames"], version=2, timeout=5000)
    edited = canvas_rgb(page)[2]
    out = tmp_path / "out"
    out.mkdir()
    assert edited == as_rgb(render_ppm(scene, 640, 360, out)["id"])
    assert page.locator("#error").is_hidden()

    scene.write_text(json.dumps(text).replace('"radius": 0.5', '"radius": "big"'))
    expected_error = render_error(scene)
    page.wait_for_function("text => document.getElementById('error').textContent === text", arg=expected_error,
                           timeout=5000)
    assert page.locator("#error").is_visible()
    assert "objects[0].radius" in expected_error
    page.keyboard.press("2")  # the last good scene still renders
    state = wait_for_full_frame(page, after=state["full_frames"])
    assert state["last_frame"]["version"] == 2
    page.keyboard.press("1")
    state = wait_for_full_frame(page, after=state["full_frames"])
    assert canvas_rgb(page)[2] == edited

    scene.write_text(json.dumps(text))
    state = wait_for_full_frame(page, after=state["full_frames"], version=3, timeout=5000)
    page.wait_for_function("() => document.getElementById('error').hidden", timeout=5000)


def test_save_scene_with_this_camera(start_viewer, page, tmp_path):
    scene = course_scene("bunny.json")
    viewer = start_viewer(scene)
    state = open_viewer(page, viewer)
    drag(page, -80, 25)
    state = wait_for_full_frame(page, after=state["full_frames"])
    shown = json.loads(page.locator("#camera-json").text_content())
    assert shown == {"camera": state["camera"]}
    with page.expect_download() as download_info:
        page.click("#save")
    saved_path = tmp_path / "saved.json"
    download_info.value.save_as(saved_path)
    saved = json.loads(saved_path.read_text())
    original = json.loads(scene.read_text())
    assert saved["camera"] == state["camera"] and saved["objects"] == original["objects"]
    assert download_info.value.suggested_filename == "bunny.json"
    # The saved scene renders what the page shows.
    (tmp_path / "bunny.stl").write_bytes((scene.parent / "bunny.stl").read_bytes())
    out = tmp_path / "out"
    out.mkdir()
    assert canvas_rgb(page)[2] == as_rgb(render_ppm(saved_path, 640, 360, out)["id"])
