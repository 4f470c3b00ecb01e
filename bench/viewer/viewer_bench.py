#!/usr/bin/env python3
"""The viewer's speed: server-side frame times (640x360 and 1920x1080, each pass, the default
scene and the course bunny) and frames per second in headless Chromium during a scripted
orbit. Prints figures; asserts nothing (targets: <= 15 ms per 640x360 frame server-side,
>= 20 frames/s in the browser at 640x360).

    .venv/bin/python bench/viewer/viewer_bench.py [--cli build/release/raycast] [--repeat 21]
"""

import argparse
import json
import os
import pathlib
import statistics
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "viewer" / "tests"))

import viewer_support as support  # noqa: E402  (the tests' helpers: a running viewer, camera queries)
from viewer_browser import launch  # noqa: E402


def server_times(viewer, camera, width, height, pass_name, repeat):
    """Medians of the render time the server reports and of the whole request, in ms."""
    render, total = [], []
    for seq in range(1, repeat + 3):
        path = (f"/api/frame?{support.camera_query(camera, width, height)}&pass={pass_name}"
                f"&client=bench{width}{pass_name}&seq={seq}")
        start = time.perf_counter()
        status, headers, _ = viewer.get(path, timeout=120)
        elapsed = (time.perf_counter() - start) * 1e3
        assert status == 200, status
        if seq > 2:  # two warm-up frames
            render.append(float(headers["X-Raycast-Render-Ms"]))
            total.append(elapsed)
    return statistics.median(render), statistics.median(total)


def render_command_ms(scene, width, height, pass_name, repeat):
    """The median render_ms of `raycast render --stats` for the same frame, measured alongside."""
    import subprocess
    import tempfile
    with tempfile.TemporaryDirectory() as folder:
        result = subprocess.run([str(support.raycast_cli()), "render", str(scene), "-o", folder, "-W", str(width),
                                 "-H", str(height), "--passes", pass_name, "--stats", "--repeat", str(repeat)],
                                check=True, capture_output=True, text=True, timeout=600)
    return json.loads(result.stdout)["render_ms"]


def browser_fps(playwright, viewer, seconds, preview):
    """Frames drawn per second (all, and full-resolution) while the mouse orbits for `seconds`."""
    chromium = launch(playwright)
    page = chromium.new_page(viewport={"width": 1400, "height": 900})
    page.goto(viewer.url + "/" + ("" if preview else "#no-preview"))
    page.wait_for_function("() => window.raycastViewer !== undefined && window.raycastViewer.full_frames >= 1 && !window.raycastViewer.in_flight",
                           timeout=30000)
    box = page.locator("#view").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    # The orbit is scripted inside the page, one pointer move per animation frame, so that
    # the driver's round trips do not limit the rate; the page's own handlers take the moves.
    frames, full_frames, moves, elapsed = page.evaluate("""async (seconds) => {
        const canvas = document.getElementById("view");
        const box = canvas.getBoundingClientRect();
        const state = window.raycastViewer;
        const before = [state.frames, state.full_frames];
        const start = performance.now();
        let moves = 0;
        while (performance.now() - start < seconds * 1000) {
            await new Promise(requestAnimationFrame);
            moves += 1;
            canvas.dispatchEvent(new PointerEvent("pointermove", {
                bubbles: true, pointerId: 1, buttons: 1,
                clientX: box.left + box.width / 2 + 150 * Math.sin(moves / 30),
                clientY: box.top + box.height / 2 + 20 * Math.cos(moves / 45) }));
        }
        const elapsed = (performance.now() - start) / 1000;
        return [state.frames - before[0], state.full_frames - before[1], moves, elapsed];
    }""", seconds)
    page.mouse.up()
    chromium.close()
    return frames / elapsed, full_frames / elapsed, moves / elapsed


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cli", help="the raycast binary (default: $RAYCAST_CLI or build/release/raycast)")
    parser.add_argument("--repeat", type=int, default=21, help="frames timed per size and pass (median)")
    parser.add_argument("--orbit-seconds", type=float, default=4.0, help="length of the scripted orbit")
    parser.add_argument("--only", choices=["server", "browser"], help="run one half only")
    args = parser.parse_args()
    if args.cli:
        os.environ["RAYCAST_CLI"] = args.cli
    scenes = [("default", support.default_scene())]
    bunny = support.SHARED / "data" / "bunny.json"
    if bunny.exists():
        scenes.append(("course bunny", bunny))
    else:
        print(f"(course bunny not found at {bunny}: skipped)")

    results = {"server": [], "browser": []}
    if args.only != "browser":
        server_table(scenes, args.repeat, results)
    if args.only != "server":
        browser_table(scenes, args.orbit_seconds, results)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
    print()
    print(json.dumps(results))


def server_table(scenes, repeat, results):
    print(f"raycast view, {os.cpu_count()} cores, median of {repeat} frames after 2 warm-up frames")
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    print("| scene | size | pass | viewer render ms | viewer request ms | raycast render ms (same frame) |")
    print("|---|---|---|---:|---:|---:|")
    for name, scene in scenes:
        viewer = support.Viewer(scene)
        try:
            server_rows(name, scene, viewer, repeat, results)
        finally:
            viewer.stop()
    print()


def server_rows(name, scene, viewer, repeat, results):
    """One table row per size and pass of one scene."""
    camera = json.loads(pathlib.Path(scene).read_text())["camera"]
    for width, height in [(640, 360), (1920, 1080)]:
        for pass_name in ("id", "depth", "normal"):
            render_ms, request_ms = server_times(viewer, camera, width, height, pass_name, repeat)
            command_ms = render_command_ms(scene, width, height, pass_name, repeat)
            results["server"].append(dict(scene=name, width=width, height=height, pass_name=pass_name,
                                          render_ms=render_ms, request_ms=request_ms, command_ms=command_ms))
            print(f"| {name} | {width}x{height} | {pass_name} | {render_ms:.1f} | {request_ms:.1f} | "
                  f"{command_ms:.1f} |")


def browser_table(scenes, orbit_seconds, results):
    from playwright.sync_api import sync_playwright
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    print(f"headless Chromium, scripted orbit of {orbit_seconds:g} s at 640x360 (id pass)")
    print("| scene | while moving | frames/s drawn | full-resolution frames/s | mouse moves/s |")
    print("|---|---|---:|---:|---:|")
    with sync_playwright() as playwright:
        for name, scene in scenes:
            viewer = support.Viewer(scene)
            try:
                for preview in (False, True):
                    fps, full_fps, moves = browser_fps(playwright, viewer, orbit_seconds, preview)
                    mode = "320x180 previews" if preview else "640x360 frames"
                    results["browser"].append(dict(scene=name, preview=preview, fps=fps, full_fps=full_fps))
                    print(f"| {name} | {mode} | {fps:.1f} | {full_fps:.1f} | {moves:.0f} |")
            finally:
                viewer.stop()


if __name__ == "__main__":
    main()
