"""Headless Chromium for the viewer's browser tests: Debian's chromium, driven by Playwright
(Playwright's own browser download is not reachable here, so it is given the system one)."""

import base64
import pathlib

import pytest

CHROMIUM = pathlib.Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def launch(playwright):
    """Debian's Chromium, headless, or a skip saying why not."""
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (/usr/bin/chromium; scripts/install-deps installs it)")
    return playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True)


def canvas_rgb(page):
    """The canvas's pixels, RGB bytes row by row, and its size."""
    width, height, data = page.evaluate("""() => {
        const canvas = document.getElementById("view");
        const rgba = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data;
        let text = "";
        for (let k = 0; k < rgba.length; k += 4)
            text += String.fromCharCode(rgba[k], rgba[k + 1], rgba[k + 2]);
        return [canvas.width, canvas.height, btoa(text)];
    }""")
    return width, height, base64.b64decode(data)


def as_rgb(image):
    """RGB bytes of a PPM image from conftest.read_ppm (grey repeated for P5)."""
    _, _, channels, pixels = image
    return pixels if channels == 3 else bytes(b for grey in pixels for b in (grey, grey, grey))


def wait_for_full_frame(page, after=0, version=None, timeout=20000):
    """Waits until a full-resolution frame newer than `after` full frames is drawn (of a given
    scene version) and nothing is in flight; returns the page's state."""
    page.wait_for_function(
        """([after, version]) => {
            const s = window.raycastViewer;
            return s !== undefined && s.full_frames > after && s.last_frame && !s.last_frame.preview && !s.in_flight &&
                   !s.wanted && !s.moving && (version === null || s.last_frame.version === version);
        }""", arg=[after, version], timeout=timeout)
    return page.evaluate("() => window.raycastViewer")
