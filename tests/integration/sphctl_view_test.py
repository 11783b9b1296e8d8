#!/usr/bin/python3
"""`sphctl view` against the real sphd: the page and its assets over HTTP, frames over the
WebSocket (Debian's python3-websocket) checked against the scene and the documented message
layout, latest-only delivery (a browser that stops reading never stalls the run), play, pause and
colour controls, attaching to a session another client steps, Ctrl-C deleting the session, and
the errors (port in use, bad field, unknown session, missing file).

usage: sphctl_view_test.py SPHD SPHCTL SCENES_DIR THREE_DIR
"""
import json
import math
import os
import signal
import socket
import ssl
import struct
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request

import numpy as np
import websocket  # python3-websocket

SPHD, SPHCTL, SCENES, THREE = sys.argv[1:5]
WORK = tempfile.mkdtemp(prefix="sphctl-view-test-")
failures = []
passed = 0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print("FAIL:", what, file=sys.stderr, flush=True)


class Server:
    def __init__(self, *args):
        self.port_file = os.path.join(WORK, f"port-{time.time_ns()}")
        self.log = open(os.path.join(WORK, "sphd.log"), "a")
        self.proc = subprocess.Popen([SPHD, "--listen", "127.0.0.1:0", "--port_file",
                                      self.port_file, *args], stdout=self.log, stderr=self.log)
        for _ in range(1000):
            if os.path.exists(self.port_file) and open(self.port_file).read().strip():
                break
            time.sleep(0.01)
        self.address = "127.0.0.1:" + open(self.port_file).read().strip()

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(timeout=15)


def ctl(server, *args):
    return subprocess.run([SPHCTL, "--server", server.address, *args], capture_output=True,
                          timeout=120)


def get_json(server, *args):
    r = ctl(server, "--json", *args)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.decode().splitlines()[0])


class View:
    """A running `sphctl view`; its URL from its first line of --json output."""

    def __init__(self, server, *args, globals_=(), tls_ca=None):
        self.err = open(os.path.join(WORK, f"view-{time.time_ns()}.err"), "w+")
        self.tls = ssl.create_default_context(cafile=tls_ca) if tls_ca else None
        self.tls_ca = tls_ca
        self.proc = subprocess.Popen([SPHCTL, "--server", server.address, *globals_, "--json",
                                      "view", *args], stdout=subprocess.PIPE, stderr=self.err)
        line = self.proc.stdout.readline().decode()
        assert line, "sphctl view printed no URL: " + self.stderr()
        self.info = json.loads(line)
        self.url = self.info["url"]
        self.session = self.info["session"]

    def stderr(self):
        self.err.flush()
        self.err.seek(0)
        return self.err.read()

    def base(self):
        """The URL without its query (the token)."""
        return self.url.split("?")[0].rstrip("/")

    def token(self):
        q = urllib.parse.urlparse(self.url).query
        return urllib.parse.parse_qs(q).get("token", [None])[0]

    def query(self):
        return f"?token={self.token()}" if self.token() else ""

    def http(self, path, body=None, headers=None, token=True):
        """`path` with the token (unless token=False); (status, body, type, headers)."""
        url = self.base() + path + (self.query() if token else "")
        req = urllib.request.Request(url, data=body, headers=headers or {},
                                     method="POST" if body is not None else "GET")
        try:
            with urllib.request.urlopen(req, timeout=30, context=self.tls) as r:
                return r.status, r.read(), r.headers.get("Content-Type", ""), r.headers
        except urllib.error.HTTPError as e:
            return e.code, e.read(), e.headers.get("Content-Type", ""), e.headers

    def state(self):
        return json.loads(self.http("/api/state")[1])

    def control(self, what):
        return self.http("/api/control", what.encode())

    def socket(self, token=True, **kw):
        url = self.base().replace("https://", "wss://").replace("http://", "ws://") + "/ws"
        sslopt = {"ca_certs": self.tls_ca} if self.tls_ca else None
        return websocket.create_connection(url + (self.query() if token else ""), timeout=30,
                                           sslopt=sslopt, **kw)

    def stop(self, sig=signal.SIGINT):
        self.proc.send_signal(sig)
        rc = self.proc.wait(timeout=30)
        return rc


def parse(message):
    """The frame message of client/view/view_frame.h as a dict."""
    magic = message[:4]
    version, dim, n = struct.unpack_from("<3I", message, 4)
    t, step, rate = struct.unpack_from("<3d", message, 16)
    lo, hi = struct.unpack_from("<2f", message, 40)
    flags, fluid, missed, seq = struct.unpack_from("<4I", message, 48)
    at = 64
    pos = struct.unpack_from(f"<{3 * n}f", message, at)
    at += 12 * n
    values = None
    if flags & 1:
        values = struct.unpack_from(f"<{n}f", message, at)
        at += 4 * n
    kind = None
    if flags & 2:
        kind = message[at:at + n]
        at += (n + 3) // 4 * 4
    surface = None
    if flags & 8:
        nv, nf = struct.unpack_from("<2I", message, at)
        at += 8
        vertices = struct.unpack_from(f"<{3 * nv}f", message, at)
        at += 12 * nv
        faces = struct.unpack_from(f"<{dim * nf}I", message, at)
        at += 4 * dim * nf
        surface = dict(nv=nv, nf=nf, vertices=vertices, faces=faces)
    return dict(magic=magic, version=version, dim=dim, n=n, time=t, step=step, rate=rate, lo=lo,
                hi=hi, flags=flags, fluid=fluid, missed=missed, seq=seq, pos=pos, values=values,
                kind=kind, surface=surface, size=len(message), end=at)


def next_frame(ws):
    ws.send("next")
    op, data = ws.recv_data()
    assert op == websocket.ABNF.OPCODE_BINARY, op
    return parse(data)


def steps_in(server, name, seconds):
    a = get_json(server, "get", name)["diagnostics"]["step"]
    time.sleep(seconds)
    return get_json(server, "get", name)["diagnostics"]["step"] - a


def refused_socket(v, **kw):
    """Whether the WebSocket handshake is refused."""
    try:
        ws = v.socket(**kw)
    except Exception:  # civetweb closes the connection: a handshake or socket error
        return True
    try:
        ws.send("next")
        ws.recv_data()
        return False
    except Exception:
        return True
    finally:
        ws.close()


def self_signed(name):
    """A certificate and key for localhost and 127.0.0.1 (openssl)."""
    cert, key = os.path.join(WORK, name + ".crt"), os.path.join(WORK, name + ".key")
    subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt",
                    "ec_paramgen_curve:prime256v1", "-nodes", "-keyout", key, "-out", cert,
                    "-days", "2", "-subj", "/CN=localhost", "-addext",
                    "subjectAltName=DNS:localhost,IP:127.0.0.1"], check=True,
                   capture_output=True)
    return cert, key


def access(server, scene_path):
    """Beyond 127.0.0.1 the page and its socket need the random token of the printed URL; the
    view reaches an sphd with TLS and a token through sphctl's own --tls-ca and --token-file."""
    # ---- --bind 0.0.0.0: a token in the URL, required of every request and the socket -----------
    v = View(server, scene_path, "--port", "0", "--bind", "0.0.0.0")
    tok = v.token()
    check(tok is not None and len(tok) == 32 and all(c in "0123456789abcdef" for c in tok),
          f"--bind 0.0.0.0: a 128-bit token in the URL: {v.url}")
    for path in ("/", "/view.js", "/api/info", "/api/state", "/three/three.module.min.js"):
        status, body, _, _ = v.http(path, token=False)
        check(status == 403 and b"access token" in body, f"{path} without the token: {status}")
    status, _, _, _ = v.http("/api/control", b"pause", token=False)
    check(status == 403 and v.state()["playing"] is True, "control without the token: 403, ignored")
    status, _, _, _ = v.http("/api/info?token=" + "0" * 32, token=False)
    check(status == 403, f"a wrong token: {status}")
    status, body, _, headers = v.http("/")
    cookie = headers.get("Set-Cookie", "")
    check(status == 200 and b"importmap" in body, f"/ with the token: {status}")
    check(cookie.startswith(f"sphview_{v.info['port']}={tok};") and "HttpOnly" in cookie and
          "SameSite=Strict" in cookie, f"the page sets the token as a cookie: {cookie}")
    # The page's scripts load with the cookie alone, as a browser loads them.
    status, body, _, _ = v.http("/view.js", headers={"Cookie": cookie.split(";")[0]}, token=False)
    check(status == 200 and b"withToken" in body, f"/view.js with the cookie: {status}")
    status, _, _, _ = v.http("/view.js", headers={"Cookie": f"sphview_{v.info['port']}=nope"},
                             token=False)
    check(status == 403, "a wrong cookie: 403")
    check(refused_socket(v, token=False), "the socket without the token is refused")
    ws = v.socket(header=[f"Cookie: {cookie.split(';')[0]}"], token=False)
    check(next_frame(ws)["magic"] == b"SPHV", "the socket with the cookie gets frames")
    ws.close()
    ws = v.socket()
    check(next_frame(ws)["n"] > 0, "the socket with ?token gets frames")
    ws.close()
    check(v.stop() == 0, "--bind 0.0.0.0 view ends with exit 0")
    # On 127.0.0.1 (the default) no token is asked.
    v = View(server, scene_path, "--port", "0")
    check(v.token() is None and v.http("/", token=False)[0] == 200, f"127.0.0.1: no token: {v.url}")
    v.stop()

    # ---- the view through an sphd with TLS and a bearer token: sphctl's own flags ---------------
    scert, skey = self_signed("sphd")
    token_file = os.path.join(WORK, "token")
    with open(token_file, "w") as f:
        f.write("view-test-token\n")
    secure = Server("--tls_cert_file", scert, "--tls_key_file", skey, "--auth_token_file",
                    token_file)
    v = View(secure, scene_path, "--port", "0", globals_=("--tls-ca", scert, "--token-file",
                                                        token_file))
    ws = v.socket()
    a = next_frame(ws)
    b = next_frame(ws)
    check(a["n"] > 0 and b["step"] > a["step"], "view through sphd's TLS and token: frames step on")
    ws.close()
    check(v.stop() == 0, "TLS+token view ends with exit 0")
    for flags, code, what in ((("--tls-ca", scert), 7, "without the token"),
                              (("--token-file", token_file), 6, "without the CA")):
        r = subprocess.run([SPHCTL, "--server", secure.address, *flags, "view", scene_path,
                            "--port", "0"], capture_output=True, timeout=60)
        check(r.returncode == code, f"view {what}: exit {r.returncode} {r.stderr!r}")
    check(secure.stop() == 0, "the TLS sphd exits 0")


def surface_view(server):
    """--surface: each message carries the fluid's outline (2D) after the particles, closed and
    around them; "surface off" and "surface on" switch it; a bad --surface-params ends the view
    naming the field."""
    drop = json.load(open(os.path.join(SCENES, "elliptical_drop.json")))
    drop["particle_spacing"] = 0.05
    path = os.path.join(WORK, "drop_view.json")
    json.dump(drop, open(path, "w"))
    v = View(server, path, "--port", "0", "--surface", "--watch")
    info = json.loads(v.http("/api/info")[1])
    check(info.get("surface") is True, f"--surface: /api/info surface {info.get('surface')}")
    ws = v.socket()
    f = next_frame(ws)
    s = f["surface"]
    check(f["flags"] & 8 and s is not None and s["nf"] > 50 and f["size"] == f["end"],
          f"--surface: flag {f['flags']}, surface {s and (s['nv'], s['nf'])}, size {f['size']} "
          f"vs layout {f['end']}")
    if s:
        faces = np.array(s["faces"]).reshape(-1, 2)
        vert = np.array(s["vertices"]).reshape(-1, 3)
        check(faces.max() < s["nv"] and np.array_equal(np.sort(faces[:, 0]), np.sort(faces[:, 1])),
              "--surface: segments index the vertices and close")
        a, b = vert[faces[:, 0]], vert[faces[:, 1]]
        area = float((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum() / 2)
        n = f["fluid"]
        check(abs(area / (n * 0.05 ** 2) - 1) < 0.03 and np.all(vert[:, 2] == 0),
              f"--surface: the outline's area {area} vs N dx^2 {n * 0.05 ** 2}")
    check(v.state().get("surface") is True and v.state().get("surface_faces", 0) > 50,
          f"state with the surface: {v.state()}")
    check(v.control("surface off")[0] == 200, "surface off")
    g = next_frame(ws)
    check(not g["flags"] & 8 and g["surface"] is None and v.state()["surface"] is False,
          f"surface off: flags {g['flags']}")
    check(v.control("surface on")[0] == 200, "surface on")
    h = next_frame(ws)
    check(h["flags"] & 8 and h["surface"]["nf"] == s["nf"],
          f"surface on (paused: the same state): flags {h['flags']}")
    check(v.control("play")[0] == 200, "play with the surface")
    k = next_frame(ws)
    k = next_frame(ws)
    check(k["step"] > 0 and k["flags"] & 8, f"stepping with the surface: step {k['step']}")
    ws.close()
    check(v.stop() == 0, "--surface view exits 0")
    r = ctl(server, "view", path, "--port", "0", "--surface-params", "voxel=0.05")
    check(r.returncode != 0 and b"frame.surface.voxel_factor" in r.stderr,
          f"bad --surface-params: {r.returncode} {r.stderr!r}")
    r = ctl(server, "view", path, "--port", "0", "--surface-params", "size=3")
    check(r.returncode == 2 and b"size" in r.stderr, f"unknown --surface-params: {r.stderr!r}")


def main():
    server = Server()
    scene_path = os.path.join(SCENES, "dam_break_2d.json")
    scene = json.load(open(scene_path))
    lo = [scene["domain"]["lo"][k] for k in "xyz"]
    hi = [scene["domain"]["hi"][k] for k in "xyz"]

    # ---- a scene file: created, stepped, shown -------------------------------------------
    v = View(server, scene_path, "--port", "0")
    check(v.url.startswith("http://127.0.0.1:") and v.info["port"] > 0, f"url {v.url}")
    facts = get_json(server, "get", v.session)["facts"]
    num_fluid, num_solid = int(facts["num_fluid"]), int(facts["num_solid"])

    status, body, mime, _ = v.http("/")
    check(status == 200 and b"importmap" in body and mime.startswith("text/html"),
          f"GET / -> {status} {mime}")
    for path, local in [("/three/three.module.min.js", "three.module.min.js"),
                        ("/three/three.core.min.js", "three.core.min.js"),
                        ("/three/addons/controls/OrbitControls.js",
                         "addons/controls/OrbitControls.js"),
                        ("/three/LICENSE", "LICENSE")]:
        status, body, mime, _ = v.http(path)
        check(status == 200 and body == open(os.path.join(THREE, local), "rb").read(),
              f"GET {path} is the vendored file")
    status, body, mime, _ = v.http("/view.js")
    check(status == 200 and "javascript" in mime and b"OrbitControls" in body, "GET /view.js")
    check(v.http("/no-such-file")[0] == 404, "unknown path: 404")
    info = json.loads(v.http("/api/info")[1])
    check(info["dimension"] == 2 and info["num_fluid"] == num_fluid and info["own"] is True and
          info["color_by"] == "speed" and info["range"] is None,
          f"/api/info {info}")
    check({f["name"]: f["unit"] for f in info["color_fields"]}.get("pressure") == "Pa",
          "/api/info lists pressure in Pa")

    ws = v.socket()
    frames = [next_frame(ws) for _ in range(6)]
    f0 = frames[0]
    check(f0["magic"] == b"SPHV" and f0["version"] == 1 and f0["dim"] == 2, "message header")
    check(f0["n"] == num_fluid + num_solid and f0["fluid"] == num_fluid,
          f"particles {f0['n']} (fluid {f0['fluid']}), scene {num_fluid} + {num_solid}")
    check(f0["size"] == f0["end"] == 64 + 17 * f0["n"] + (-f0["n"]) % 4,
          f"message size {f0['size']}, expected from the layout {f0['end']}")
    check(all(b["step"] > a["step"] for a, b in zip(frames, frames[1:])),
          f"steps increase: {[f['step'] for f in frames]}")
    check(all(b["seq"] > a["seq"] for a, b in zip(frames, frames[1:])), "sequence increases")
    check(all(b["time"] > a["time"] for a, b in zip(frames, frames[1:])), "time increases")
    last = frames[-1]
    spacing = scene["particle_spacing"]
    fluid_ok = solid_ok = True
    for i in range(last["n"]):
        p = last["pos"][3 * i:3 * i + 3]
        if not all(math.isfinite(c) for c in p) or p[2] != 0:
            fluid_ok = False
        margin = 1e-6 if last["kind"][i] == 0 else 8 * spacing  # wall layers lie outside
        if not all(lo[k] - margin <= p[k] <= hi[k] + margin for k in range(2)):
            if last["kind"][i] == 0:
                fluid_ok = False
            else:
                solid_ok = False
    check(fluid_ok, "fluid positions finite, z = 0 and inside the domain")
    check(solid_ok, "solid positions next to the domain")
    check(list(last["kind"][:num_fluid]) == [0] * num_fluid and
          list(last["kind"][num_fluid:]) == [1] * num_solid, "kind: fluid then solids")
    check(all(math.isfinite(x) and x >= 0 for x in last["values"]), "speeds finite, >= 0")
    check(last["lo"] < last["hi"] and last["flags"] & 4, f"range {last['lo']}..{last['hi']}, stepping")
    check(last["rate"] > 0, f"steps/s {last['rate']}")

    # ---- latest-only: a browser that stops reading holds up only itself ------------------------
    base = steps_in(server, v.session, 2.0)
    stalled = v.socket()
    for _ in range(300):  # asks for many frames and never reads one
        stalled.send("next")
    time.sleep(1.0)
    during = steps_in(server, v.session, 2.0)
    check(during > 0 and during >= 0.5 * base,
          f"steps in 2 s with a stalled browser {during}, without {base}")
    a = next_frame(ws)
    # A reader that pauses misses the frames sphctl got meanwhile; how many arrive in a pause
    # depends on the machine (a sanitizer build steps far slower: under ASan with surfaces in
    # the page 4 s once held no missed frame), so the pauses grow until some frame was missed.
    for pause in (0.3, 1.0, 2.0, 4.0, 8.0, 16.0):
        time.sleep(pause)
        b = next_frame(ws)
        if b["missed"] > 0:
            break
    check(b["step"] > a["step"], "the reading browser still gets new frames beside the stalled one")
    check(b["missed"] > 0, "frames dropped for the slow reader are counted")
    check(v.state()["browsers"] == 2, f"two browsers: {v.state()}")
    stalled.close()

    # ---- controls ------------------------------------------------------------------------------
    status, body, _, _ = v.control("pause")
    check(status == 200 and v.state()["playing"] is False, "pause")
    time.sleep(0.5)
    check(steps_in(server, v.session, 1.0) == 0, "paused: no steps")
    p = next_frame(ws)  # the pause republishes the frame, marked not stepping
    check(not p["flags"] & 4, "the frame after pause says not stepping")
    status, body, _, _ = v.control("color-by pressure")
    check(status == 200, "color-by pressure")
    pf = next_frame(ws)
    check(pf["step"] == p["step"] and pf["values"] != p["values"] and
          any(x != 0 for x in pf["values"][:num_fluid]), "recoloured by pressure while paused")
    status, body, _, _ = v.control("color-by temperature")
    check(status == 400 and b"temperature" in body and b"speed" in body,
          f"bad colour field: {status} {body!r}")
    status, body, _, _ = v.control("dance")
    check(status == 400 and b"dance" in body, "unknown control: 400")
    check(v.http("/api/control")[0] == 400, "GET /api/control: 400")
    status, body, _, _ = v.control("play")
    check(status == 200, "play")
    time.sleep(0.5)
    check(steps_in(server, v.session, 1.0) > 0, "playing again: steps")
    check(next_frame(ws)["step"] > pf["step"], "frames go on after play")
    ws.close()

    # ---- Ctrl-C: the session is deleted, exit 0 -------------------------------------------------
    rc = v.stop()
    check(rc == 0, f"Ctrl-C: exit {rc}, {v.stderr()}")
    check("deleted " + v.session in v.stderr(), "says it deleted the session")
    listed = ctl(server, "--json", "list").stdout.decode()
    check(v.session not in listed, "session gone after Ctrl-C")

    # ---- attach by name: watch what another client steps; play steps it; not deleted ----------
    name = get_json(server, "create", scene_path)["name"]
    w = View(server, name, "--port", "0", "--color-by", "density", "--range", "990:1010")
    check(w.state()["playing"] is False, "NAME: starts watching")
    ws = w.socket()
    first = next_frame(ws)
    check(first["step"] == 0 and first["lo"] == 990 and first["hi"] == 1010,
          f"NAME: the current state first, fixed range ({first['step']}, {first['lo']}..{first['hi']})")
    stream = subprocess.Popen([SPHCTL, "--server", server.address, "stream", name,
                               "--every-steps", "2", "--frames", "40", "--format", "raw"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    watched = next_frame(ws)  # (the other stream's first frame is the state it starts from)
    for _ in range(20):
        if watched["step"] > 0:
            break
        watched = next_frame(ws)
    check(watched["step"] > 0 and not watched["flags"] & 4,
          f"watching another client's stream: step {watched['step']}")
    stream.wait(timeout=120)
    check(w.control("play")[0] == 200, "NAME: play")
    s1 = next_frame(ws)["step"]
    time.sleep(0.5)
    s2 = next_frame(ws)["step"]
    check(s2 > s1 and steps_in(server, name, 0.5) > 0, "NAME: play steps the session")
    ws.close()
    rc = w.stop(signal.SIGTERM)
    check(rc == 0, f"SIGTERM: exit {rc}")
    check(name in ctl(server, "--json", "list").stdout.decode(), "an attached session is kept")

    # ---- the session deleted by someone else ends the view ----------------------------------
    d = View(server, name, "--port", "0")
    ws = d.socket()
    next_frame(ws)
    check(ctl(server, "delete", name).returncode == 0, "delete under the view")
    rc = d.proc.wait(timeout=30)
    check(rc != 0 and "deleted" in d.stderr(), f"deleted session: exit {rc}, {d.stderr()}")
    ws.close()

    surface_view(server)
    access(server, scene_path)

    # ---- errors --------------------------------------------------------------------------------
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    r = ctl(server, "view", scene_path, "--port", str(port))
    err = r.stderr.decode()
    check(r.returncode != 0 and str(port) in err and "in use" in err,
          f"port in use: exit {r.returncode}, {err}")
    check("sessions/" not in ctl(server, "list").stdout.decode(),
          "port in use: no session left behind")
    busy.close()
    r = ctl(server, "view", scene_path, "--port", "0", "--color-by", "temperature")
    check(r.returncode == 2 and b"temperature" in r.stderr and b"pressure" in r.stderr,
          f"bad --color-by: {r.returncode} {r.stderr!r}")
    r = ctl(server, "view", scene_path, "--port", "0", "--fields", "position,heat")
    check(r.returncode == 2 and b"heat" in r.stderr, f"bad --fields: {r.stderr!r}")
    r = ctl(server, "view", scene_path, "--port", "0", "--range", "5:1")
    check(r.returncode == 2 and b"--range" in r.stderr, f"bad --range: {r.stderr!r}")
    r = ctl(server, "view", "sessions/nosuch", "--port", "0")
    check(r.returncode == 3 and b"sessions/nosuch" in r.stderr and b"not found" in r.stderr,
          f"unknown session: {r.returncode} {r.stderr!r}")
    r = ctl(server, "view", os.path.join(WORK, "missing.json"), "--port", "0")
    check(r.returncode == 3 and b"missing.json" in r.stderr, f"missing scene: {r.stderr!r}")
    r = ctl(server, "view", "--help")
    out = r.stdout.decode()
    check(r.returncode == 0 and "--port" in out and "--color-by" in out and "--range" in out and
          "example:" in out, "view --help")

    check(server.stop() == 0, "sphd exits 0")
    print(f"{passed} checks passed, {len(failures)} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
