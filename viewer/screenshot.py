#!/usr/bin/env python3
"""Takes the README's screenshot of the viewer (docs/viewer.png): the default scene in headless
Chromium after a short orbit, the probe on the torus knot.

    .venv/bin/python viewer/screenshot.py [--cli build/release/raycast] [--output docs/viewer.png]
"""

import argparse
import os
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "viewer" / "tests"))

import viewer_support as support  # noqa: E402  (the tests' helpers: a running viewer, camera queries)
from viewer_browser import launch, wait_for_full_frame  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cli", help="the raycast binary (default: $RAYCAST_CLI or build/release/raycast)")
    parser.add_argument("--output", default=str(REPO / "docs" / "viewer.png"))
    args = parser.parse_args()
    if args.cli:
        os.environ["RAYCAST_CLI"] = args.cli
    from playwright.sync_api import sync_playwright
    viewer = support.Viewer(support.default_scene())
    try:
        with sync_playwright() as playwright:
            chromium = launch(playwright)
            page = chromium.new_page(viewport={"width": 1000, "height": 470})
            page.goto(viewer.url + "/")
            state = wait_for_full_frame(page)
            page.keyboard.press("3")
            state = wait_for_full_frame(page, after=state["full_frames"])
            box = page.locator("#view").bounding_box()
            page.mouse.move(box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5)
            page.mouse.down()
            page.mouse.move(box["x"] + box["width"] * 0.42, box["y"] + box["height"] * 0.47, steps=8)
            page.mouse.up()
            state = wait_for_full_frame(page, after=state["full_frames"])
            page.mouse.move(box["x"] + box["width"] * 0.47, box["y"] + box["height"] * 0.36)
            page.wait_for_function("() => document.getElementById('probe-object').textContent !== '-'")
            page.wait_for_timeout(300)
            page.screenshot(path=args.output)
            chromium.close()
    finally:
        viewer.stop()
    print(f"wrote {args.output} ({pathlib.Path(args.output).stat().st_size} bytes)")


if __name__ == "__main__":
    main()
