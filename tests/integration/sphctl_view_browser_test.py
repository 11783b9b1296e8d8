#!/usr/bin/python3
"""`sphctl view` in a real browser: Debian's headless Chromium (software WebGL, SwiftShader)
opens the page of a live session, driven over the DevTools protocol (python3-websocket). It
reads back what the page drew (its own pixel statistics, `?test`): particles drawn, the picture
changing as the session steps, the step count rising; takes screenshots and checks they are not
blank and hold the colour bar; presses the PNG and Pause buttons. 2D and 3D scenes.
Exits 77 (skipped) where chromium is missing.

usage: sphctl_view_browser_test.py SPHD SPHCTL SCENES_DIR [OUT_DIR]   (screenshots to OUT_DIR)
"""
import base64
import glob
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

SPHD, SPHCTL, SCENES = sys.argv[1:4]
OUT = sys.argv[4] if len(sys.argv) > 4 else None
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None:
    print("chromium not found (apt-get install chromium; deploy/install_deps.sh test): skipped")
    sys.exit(77)

import numpy as np  # noqa: E402
import matplotlib.image  # noqa: E402
import websocket  # noqa: E402  python3-websocket

WORK = tempfile.mkdtemp(prefix="sphctl-view-browser-")
failures = []
passed = 0
BACKGROUND = np.array([0x15, 0x17, 0x1c]) / 255.0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print("FAIL:", what, file=sys.stderr, flush=True)


def start_sphd():
    port_file = os.path.join(WORK, "port")
    proc = subprocess.Popen([SPHD, "--listen", "127.0.0.1:0", "--port_file", port_file],
                            stdout=subprocess.DEVNULL, stderr=open(os.path.join(WORK, "sphd.log"), "w"))
    for _ in range(1000):
        if os.path.exists(port_file) and open(port_file).read().strip():
            break
        time.sleep(0.01)
    return proc, "127.0.0.1:" + open(port_file).read().strip()


def start_view(address, scene, *args):
    proc = subprocess.Popen([SPHCTL, "--server", address, "--json", "view",
                             os.path.join(SCENES, scene), "--port", "0", *args],
                            stdout=subprocess.PIPE,
                            stderr=open(os.path.join(WORK, scene + ".err"), "w"))
    info = json.loads(proc.stdout.readline().decode())
    return proc, info


class DevTools:
    """One DevTools websocket (a page or the browser), with blocking calls."""

    def __init__(self, url):
        self.ws = websocket.create_connection(url, timeout=60, suppress_origin=True)
        self.next_id = 0

    def call(self, method, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv())
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def evaluate(self, expression):
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True,
                      awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expression}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def dataset(self):
        return json.loads(self.evaluate(
            "document.body ? JSON.stringify(document.body.dataset) : '{}'") or "{}")

    def screenshot(self):
        data = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return data, matplotlib.image.imread(io.BytesIO(data), format="png")


def start_chromium():
    profile = os.path.join(WORK, "profile")
    proc = subprocess.Popen([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu",
                             "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                             "--remote-debugging-port=0", "--remote-allow-origins=*",
                             f"--user-data-dir={profile}", "--window-size=1000,650",
                             "--no-first-run", "--disable-extensions", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    browser_url = None
    deadline = time.time() + 60
    while time.time() < deadline:
        line = proc.stderr.readline().decode()
        m = re.search(r"DevTools listening on (ws://\S+)", line)
        if m:
            browser_url = m.group(1)
            break
    assert browser_url, "chromium did not start its DevTools server"
    # (stderr keeps being read so chromium never blocks on it.)
    subprocess.Popen(["cat"], stdin=proc.stderr, stdout=open(os.path.join(WORK, "chromium.log"), "w"))
    port = re.search(r":(\d+)/", browser_url).group(1)
    pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=30))
    page = next(p for p in pages if p["type"] == "page")
    return proc, DevTools(browser_url), DevTools(page["webSocketDebuggerUrl"])


def wait_for(page, predicate, seconds=60):
    deadline = time.time() + seconds
    d = {}
    while time.time() < deadline:
        d = page.dataset()
        if d and predicate(d):
            return d
        time.sleep(0.25)
    return d


def lit_fraction(img, x0=0.0, x1=1.0):
    """Fraction of pixels (in the columns x0..x1 of the width) that are not the background."""
    h, w = img.shape[:2]
    part = img[:, int(x0 * w):int(x1 * w), :3]
    return float(np.mean(np.abs(part - BACKGROUND).sum(axis=2) > 0.1))


def look(page, browser, info, label, expect_particles, min_frames=15):
    d = wait_for(page, lambda d: int(d.get("frames", 0)) >= min_frames and
                 int(d.get("changes", 0)) >= 5)
    check(int(d.get("frames", 0)) >= min_frames, f"{label}: frames drawn {d}")
    check(int(d.get("particles", 0)) == expect_particles,
          f"{label}: {d.get('particles')} particles drawn, the session has {expect_particles}")
    pixels = 1000 * 650
    check(int(d.get("lit", 0)) > 0.02 * pixels, f"{label}: lit pixels {d.get('lit')}")
    check(int(d.get("changes", 0)) >= 5, f"{label}: the picture changes ({d.get('changes')})")
    s1 = float(d["step"])
    c1 = int(d["changes"])
    d2 = wait_for(page, lambda d: float(d["step"]) > s1 and int(d["changes"]) > c1, 30)
    check(float(d2["step"]) > s1 and int(d2["changes"]) > int(d["changes"]),
          f"{label}: the step rises ({s1} -> {d2['step']}) and the picture changes with it")
    # (Frames per second drawn are printed, not checked: SwiftShader shares this machine's cores
    # with sphd's stepping.)
    fps = float(d2.get("fps", 0))
    print(f"{label}: {d2['frames']} frames drawn, {fps} frames/s, step {d2['step']}, "
          f"{d2['lit']} lit pixels", flush=True)
    title = page.evaluate("document.title")
    check(info["session"] in title and "step" in title, f"{label}: title {title!r}")

    png, img = page.screenshot()
    if OUT:
        open(os.path.join(OUT, f"sphctl_view_{label}.png"), "wb").write(png)
    check(lit_fraction(img) > 0.03, f"{label}: the screenshot is not blank ({lit_fraction(img)})")
    # The colour bar: the viridis ends (dark purple and yellow) in the right-hand strip.
    h, w = img.shape[:2]
    strip = img[:, int(0.82 * w):, :3].reshape(-1, 3)
    yellow = np.sum((strip[:, 0] > 0.85) & (strip[:, 1] > 0.8) & (strip[:, 2] < 0.35))
    purple = np.sum((strip[:, 0] > 0.2) & (strip[:, 0] < 0.35) & (strip[:, 1] < 0.1) &
                    (strip[:, 2] > 0.25))
    check(yellow > 20 and purple > 20, f"{label}: colour bar drawn ({yellow}, {purple} pixels)")

    # The PNG button downloads the picture with its colour bar.
    downloads = os.path.join(WORK, "downloads-" + label)
    os.makedirs(downloads)
    browser.call("Browser.setDownloadBehavior", behavior="allow", downloadPath=downloads)
    page.evaluate("document.getElementById('png').click()")
    files = []
    for _ in range(120):
        files = glob.glob(os.path.join(downloads, "*.png"))
        if files:
            break
        time.sleep(0.25)
    check(len(files) == 1, f"{label}: the PNG button saved a file ({files})")
    if files:
        time.sleep(0.5)
        saved = matplotlib.image.imread(files[0])
        check(saved.shape[0] >= 600 and saved.shape[1] >= 900 and lit_fraction(saved) > 0.03 and
              lit_fraction(saved, 0.82, 1.0) > 0.03,
              f"{label}: the saved PNG is the picture with its bar ({saved.shape})")
        if OUT:
            shutil.copy(files[0], os.path.join(OUT, f"sphctl_view_{label}_button.png"))


def look_at_surface(page, label, toggle):
    """The surface: switched on by the page's box (toggle; the view paused: the state is
    fetched again with it) or by --surface; drawn with the particles hidden."""
    if toggle:
        check(page.evaluate("document.getElementById('surface').checked") is False,
              f"{label}: the surface box starts off")
        page.evaluate("document.getElementById('surface').click()")
    d = wait_for(page, lambda d: int(d.get("surfaceFaces", 0)) > 0, 60)
    check(int(d.get("surfaceFaces", 0)) > 50 and int(d.get("surfaceVertices", 0)) > 50,
          f"{label}: surface drawn with {d.get('surfaceFaces')} faces, "
          f"{d.get('surfaceVertices')} vertices")
    check(page.evaluate("document.getElementById('surface').checked") is True,
          f"{label}: the surface box is on")
    # Particles hidden: what is lit is the surface (and the domain's outline).
    page.evaluate("document.getElementById('particles').click()")
    page.evaluate("document.getElementById('solids').click()")
    frames = int(page.dataset().get("frames", 0))
    d = wait_for(page, lambda d: int(d.get("frames", 0)) > frames or toggle, 30)
    time.sleep(0.5)
    d = page.dataset()
    check(d.get("surfaceShown") == "true", f"{label}: the surface is shown ({d})")
    png, img = page.screenshot()
    if OUT:
        open(os.path.join(OUT, f"sphctl_view_{label}.png"), "wb").write(png)
    # The surface's pixels: 3D the blue mesh, 2D the white outline, with no particles drawn.
    h, w = img.shape[:2]
    body = img[int(0.2 * h):int(0.9 * h), :int(0.8 * w), :3].reshape(-1, 3)
    if label.startswith("3d"):
        shown = np.sum((body[:, 2] > 0.45) & (body[:, 2] > body[:, 0] + 0.15))
    else:
        shown = np.sum(body.min(axis=1) > 0.85)
    check(shown > 300, f"{label}: {shown} surface pixels in the screenshot")
    print(f"{label}: {d.get('surfaceFaces')} faces, {shown} surface pixels", flush=True)
    page.evaluate("document.getElementById('particles').click()")
    page.evaluate("document.getElementById('solids').click()")


def main():
    sphd, address = start_sphd()
    chromium, browser, page = start_chromium()
    page.call("Page.enable")
    page.call("Emulation.setDeviceMetricsOverride", width=1000, height=650, deviceScaleFactor=1,
              mobile=False)
    try:
        # "token": bound beyond this machine, the page, its scripts and its socket work with
        # the token of the printed URL (the scripts by the cookie the page sets).
        for label, scene, args in [("2d", "dam_break_2d.json", ()),
                                   ("3d", "dam_break_3d.json", ()),
                                   ("3d_surface", "dam_break_3d.json", ("--surface",)),
                                   ("token", "dam_break_2d.json", ("--bind", "0.0.0.0"))]:
            view, info = start_view(address, scene, *args)
            check(("?token=" in info["url"]) == (label == "token"), f"{label}: URL {info['url']}")
            facts = json.loads(subprocess.run([SPHCTL, "--server", address, "--json", "get",
                                               info["session"]], capture_output=True,
                                              timeout=60).stdout)["facts"]
            n = int(facts["num_fluid"]) + int(facts["num_solid"])
            page.call("Page.navigate",
                      url=info["url"] + ("&test" if "?" in info["url"] else "?test"))
            # (With its surface a 3D frame takes SwiftShader seconds to draw on this machine.)
            look(page, browser, info, label, n, 6 if label == "3d_surface" else 15)
            if label == "2d":
                # Pause: the button stops the stepping; the page says so.
                page.evaluate("document.getElementById('play').click()")
                d = wait_for(page, lambda d: d.get("stepping") == "false", 20)
                check(d.get("stepping") == "false", f"pause button: {d}")
                text = page.evaluate("document.getElementById('play').textContent")
                time.sleep(1.2)
                text = page.evaluate("document.getElementById('play').textContent")
                check(text == "Play", f"the button then offers Play ({text!r})")
                s = float(page.dataset()["step"])
                time.sleep(1.0)
                check(float(page.dataset()["step"]) == s, "paused: the step stays")
                look_at_surface(page, "2d_surface", toggle=True)
            if label == "3d_surface":
                look_at_surface(page, label, toggle=False)
            view.send_signal(signal.SIGINT)
            check(view.wait(timeout=30) == 0, f"{label}: sphctl view exits 0 on Ctrl-C")
    finally:
        chromium.send_signal(signal.SIGTERM)
        try:
            chromium.wait(timeout=20)
        except subprocess.TimeoutExpired:
            chromium.kill()
        sphd.send_signal(signal.SIGTERM)
        sphd.wait(timeout=15)
    print(f"{passed} checks passed, {len(failures)} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
