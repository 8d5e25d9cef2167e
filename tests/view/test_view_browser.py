"""``warpwater view STAGE`` end to end: the command serves the page, headless Chromium (WebGL on
SwiftShader) draws it, the time slider is moved with a real mouse click on the page, the page
serves no files, and Ctrl-C stops the server with exit code 130 and no traceback."""

import http.client
import os
import re
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from .conftest import ROOT


from warpwater.view.browser import BrowserError, HeadlessChromium, find_chromium

URL = re.compile(r"at (http://127\.0\.0\.1:(\d+)/)")
WIDTH, HEIGHT = 640, 360


def ctrl_c_as_in_a_terminal():
    """The child's SIGINT as a terminal user's command has it (CI may start us with it ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def water_share(img: np.ndarray) -> float:
    """Fraction of pixels of the viewer's water colour: blue clearly above red (the page's
    background and panel are white/grey, r = g = b; bodies are brown or red, r > b)."""
    r, b = img[..., 0].astype(int), img[..., 2].astype(int)
    return float(np.mean(b - r > 40))


def start_view(stage, *extra, port=0):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "warpwater", "view", os.fspath(stage), "--port", str(port),
                             "--quiet", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=ctrl_c_as_in_a_terminal)
    line = proc.stdout.readline()  # the command's one line, once the server listens
    m = URL.search(line)
    if m is None:
        proc.kill()
        out, err = proc.communicate(timeout=10)
        pytest.fail(f"view printed {line!r}; stderr: {err}")
    return proc, m.group(1), int(m.group(2))


def stop_view(proc):
    """Ctrl-C: exit 130 with one line, no traceback, within 15 s."""
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=15)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err, err
    return err


def get(port: int, path: str) -> tuple[int, bytes]:
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.request("GET", path)
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, body


@pytest.fixture(scope="module")
def browser():
    if find_chromium() is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)")
    try:
        b = HeadlessChromium(WIDTH, HEIGHT)
    except BrowserError as exc:
        pytest.skip(f"chromium cannot start here: {exc}")
    yield b
    b.close()


def wait_for(browser, cond, timeout=40.0):
    deadline = time.monotonic() + timeout
    while True:
        img = browser.screenshot()
        if cond(img) or time.monotonic() > deadline:
            return img
        time.sleep(0.5)


def slider_box(browser, index: int):
    return browser.evaluate(
        f"(() => {{ const s = document.querySelectorAll('[role=slider]')[{index}];"
        " if (!s) return null; const r = s.closest('.mantine-Slider-root').getBoundingClientRect();"
        " return [r.x, r.y, r.width, r.height, Number(s.getAttribute('aria-valuenow'))]; })()")


def test_view_draws_water_and_the_slider_moves_it(small_stage, browser):
    browser.navigate("about:blank")
    empty = wait_for(browser, lambda img: True)
    # a busy port: the command moves to the next free one and says so
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        taken = busy.getsockname()[1]
        proc, url, port = start_view(small_stage, "--paused", port=taken)
    try:
        assert port != taken
        browser.navigate(url)
        img = wait_for(browser, lambda im: water_share(im) > 0.15)
        share = water_share(img)
        # the stage camera looks across the lake from 5 m up: water fills the lower part of the frame
        assert 0.15 < share < 0.95, share
        assert np.abs(img.astype(int) - empty).mean() > 20.0  # not the empty page
        assert water_share(empty) == 0.0
        # move the time slider (the first slider: Time) with a mouse click at 80 % of its track
        box = slider_box(browser, 0)
        assert box is not None and box[4] == 0.0, box
        browser.click(box[0] + 0.8 * box[2], box[1] + 0.5 * box[3])
        moved = wait_for(browser, lambda im: np.abs(im.astype(int) - img).mean() > 0.5, timeout=20.0)
        after = slider_box(browser, 0)
        assert after[4] > 0.1, after  # the slider went to about 0.8 of 0.29 s
        diff = np.abs(moved.astype(int) - img)
        assert diff.mean() > 0.5, diff.mean()  # the water (and the bodies) moved
        assert water_share(moved) > 0.15
        # the page serves its client and nothing else: no paths outside it, not the stage
        status, body = get(port, "/")
        assert status == 200 and b"<html" in body.lower()
        stage_text = open(small_stage, "rb").read()[:200]
        for path in ("/../../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/etc/passwd",
                     "/usd_assets/crates_lake.usda", os.path.abspath(small_stage), "/crates.usda",
                     "/" + os.path.basename(small_stage), "/assets/", "/..", "/index.html/../../x"):
            status, body = get(port, path)
            assert status == 404, (path, status)
            assert b"root:" not in body and stage_text not in body
    finally:
        err = stop_view(proc) if proc.poll() is None else proc.communicate()[1]
    assert f"port {taken} is busy; serving on {port}" in err, err


def test_view_live_water_moves(browser):
    """--live: the simulation runs while watched; two screenshots a second apart differ."""
    proc, url, port = start_view(os.path.join(ROOT, "usd_assets", "crates_lake.usda"), "--live",
                                 "--resolution", "32", "--device", "cpu")
    try:
        browser.navigate(url)
        first = wait_for(browser, lambda im: water_share(im) > 0.15)
        assert water_share(first) > 0.15
        time.sleep(1.5)
        second = browser.screenshot()
        assert np.abs(second.astype(int) - first).mean() > 0.5
    finally:
        stop_view(proc)
