#!/usr/bin/python3
"""sphclient (client/python) installed with pip, offline, and run against the real sphd:
create from a file, a dict and JSON text; step; get; frames in every encoding compared with
each other and with GetSession's counts, in 2D and 3D, through 1 KiB chunks; broken chunk
sequences refused; probes as arrays equal to the diagnostics; errors as exceptions with the
status and the field; checkpoint, restore, fork; TLS and the token; the plot helper's PNG; the
README's quick start and the example client run in a venv.

usage: sphclient_test.py SPHD_BINARY REPO_ROOT
"""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

SPHD, REPO = sys.argv[1], os.path.abspath(sys.argv[2])
WORK = tempfile.mkdtemp(prefix="sphclient-test-")
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print(f"FAIL: {what}", flush=True)


def install():
    """pip install of a copy of client/python (so the build leaves nothing in the source tree),
    offline, without build isolation: what docs/python_client.md tells users to run."""
    src = os.path.join(WORK, "src")
    shutil.copytree(os.path.join(REPO, "client", "python"), src,
                    ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    site = os.path.join(WORK, "site")
    env = dict(os.environ, SPH_PROTO_DIR=os.path.join(REPO, "proto"))
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index",
                        "--no-cache-dir", "--no-build-isolation", "--target", site, src],
                       env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    for f in ("sphclient/__init__.py", "sph/v1/simulation_service_pb2.py",
              "sph/v1/simulation_service_pb2_grpc.py", "sph/v1/scene_pb2.py"):
        assert os.path.isfile(os.path.join(site, f)), f"pip install made no {f}"
    sys.path.insert(0, site)
    return src


class Sphd:
    def __init__(self, *args):
        self.port_file = os.path.join(WORK, f"port-{time.time_ns()}")
        self.log = open(os.path.join(WORK, "sphd.log"), "a")
        self.proc = subprocess.Popen([SPHD, "--listen", "127.0.0.1:0", "--port_file",
                                      self.port_file, "--core_budget", "2",
                                      "--threads_per_session", "1", "--log_level", "warn", *args],
                                     stdout=self.log, stderr=self.log)
        for _ in range(1000):
            if os.path.exists(self.port_file) and open(self.port_file).read().strip():
                break
            assert self.proc.poll() is None, f"sphd exited with {self.proc.returncode}"
            time.sleep(0.02)
        self.address = "127.0.0.1:" + open(self.port_file).read().strip()

    def stop(self):
        self.proc.terminate()
        self.proc.wait(timeout=30)


def scene_2d(probes=True):
    """A 400-particle column in a tank, with the global probes and the front."""
    s = {
        "dimension": 2,
        "domain": {"lo": {}, "hi": {"x": 2, "y": 1.5}},
        "particle_spacing": 0.05,
        "gravity": {"y": -9.81},
        "fluid": {"equation_of_state": {"tait": {"sound_speed": 40}},
                  "viscosity": {"artificial": {"alpha": 0.02}}},
        "walls": {"solid_particles": {}},
        "fluid_blocks": [{"shape": {"box": {"lo": {}, "hi": {"x": 1, "y": 1}}}}],
    }
    if probes:
        s["probes"] = [{"name": "kinetic_energy", "kind": {"kinetic_energy": {}}},
                       {"name": "max_density_error", "kind": {"max_density_error": {}}},
                       {"name": "front", "kind": {"front": {"direction": {"x": 1}}}}]
        s["probe_every_steps"] = 5
    return s


def scene_3d():
    return {
        "dimension": 3,
        "domain": {"lo": {}, "hi": {"x": 0.6, "y": 0.4, "z": 0.4}},
        "particle_spacing": 0.05,
        "gravity": {"z": -9.81},
        "fluid": {"equation_of_state": {"tait": {"sound_speed": 30}},
                  "viscosity": {"artificial": {"alpha": 0.05}}},
        "walls": {"solid_particles": {}},
        "fluid_blocks": [{"shape": {"box": {"lo": {}, "hi": {"x": 0.3, "y": 0.4, "z": 0.3}}}}],
    }


def compare_encodings(frames, facts, particles, what):
    """frames: {encoding: Frame} of one state. Each encoding's wire dtypes, counts, kind and
    id; float16 and quantized16 within their rounding of float32."""
    f32, f16, q16 = frames["float32"], frames["float16"], frames["quantized16"]
    n = facts.num_fluid + (facts.num_solid if particles == "all" else 0)
    dim = facts.dimension
    for enc, pos_dtype, other in (("float32", "f32", "f32"), ("float16", "f16", "f16"),
                                  ("quantized16", "u16", "f32")):
        f = frames[enc]
        check(f.encodings == {"position": pos_dtype, "velocity": other, "density": other,
                              "pressure": other, "kind": "u8", "id": "u32"},
              f"{what} {enc}: wire dtypes {f.encodings}")
        check(f.num_particles == n and f.dimension == dim,
              f"{what} {enc}: {f.num_particles} particles in {f.dimension}D, GetSession says "
              f"{n} in {dim}D")
        check(f.position.shape == (n, dim) and f.velocity.shape == (n, dim) and
              f.density.shape == (n,) and f.pressure.shape == (n,),
              f"{what} {enc}: shapes {f!r}")
        check(np.array_equal(f.kind, (np.arange(n) >= facts.num_fluid).astype(np.uint8)),
              f"{what} {enc}: kind is not 0 for the fluid rows and 1 for the solid rows")
        check(np.array_equal(f.id, np.arange(n, dtype=np.uint32)), f"{what} {enc}: id != row")
        check(f.step == f32.step and f.time == f32.time, f"{what} {enc}: another step")
        check(f.velocity.dtype == f.density.dtype == f.pressure.dtype == np.float32 and
              f.kind.dtype == np.uint8 and f.id.dtype == np.uint32,
              f"{what} {enc}: dtypes {f!r}")
    for name in ("position", "velocity", "density", "pressure"):
        a, b = f32.arrays[name], f16.arrays[name]
        # binary16 keeps 11 significant bits: within half an ulp, 2^-11 relative (+ subnormals).
        err = np.abs(b.astype(np.float64) - a) - (2.0 ** -11 * np.abs(a) * 1.001 + 6e-8)
        check(np.all(err <= 0), f"{what} float16 {name}: off float32 by up to "
              f"{np.max(err):.3g} past half an ulp")
        exact = np.array_equal(a.astype(np.float16).astype(np.float32), a)
        check(exact or not np.array_equal(a, b),
              f"{what} float16 {name}: equal to float32 bit for bit (not rounded?)")
    for name in ("velocity", "density", "pressure"):
        check(np.array_equal(f32.arrays[name], q16.arrays[name]),
              f"{what} quantized16 {name}: not float32 as the proto says")
    # Quantised positions: within half a step of the box for particles inside it (the fluid).
    box = q16.header.blocks[0]
    lo, hi = np.array(box.quantization_lo), np.array(box.quantization_hi)
    fluid = slice(0, facts.num_fluid)
    err = np.abs(q16.position[fluid] - f32.position[fluid].astype(np.float64))
    bound = (hi - lo) / 131070 + 1e-6 * np.maximum(np.abs(lo), np.abs(hi))
    check(np.all(err <= bound), f"{what} quantized16 positions: off float32 by {err.max(0)} "
          f"> {bound}")
    check(q16.position.dtype == np.float64 and f32.position.dtype == np.float32,
          f"{what}: dtypes {q16.position.dtype}, {f32.position.dtype}")
    if particles == "all":
        # Solids lie just outside the box and are clamped to its faces.
        solid = q16.position[facts.num_fluid:]
        check(np.all((solid >= lo - 1e-12) & (solid <= hi + 1e-12)),
              f"{what} quantized16: solids not clamped to the box")


def test_frames(sphclient, client):
    encodings = ("float32", "float16", "quantized16")
    info = client.server_info()
    check(sorted(info.encodings) == [1, 2, 3], f"server encodings {list(info.encodings)}")
    fields = ["position", "velocity", "density", "pressure", "kind", "id"]
    for scene, dim in ((scene_2d(), 2), (scene_3d(), 3)):
        with client.create_session(scene) as s:
            s.step(steps=12)
            facts = s.info().facts
            check(facts.dimension == dim, f"{dim}D scene compiled as {facts.dimension}D")
            for particles in ("fluid", "all"):
                frames = {e: s.frame(fields=fields, encoding=e, particles=particles)
                          for e in encodings}
                check(frames["float32"].step == 12, f"GetFrame step {frames['float32'].step}")
                compare_encodings(frames, facts, particles, f"{dim}D GetFrame {particles}")
            # Streams from t = 0 in each encoding: the engine is deterministic, so frame k of
            # every stream is the same state; each frame reassembled from 1 KiB chunks.
            streams = {}
            for e in encodings:
                s.reset()
                streams[e] = list(s.stream(every_steps=4, max_frames=3, fields=fields,
                                           encoding=e, particles="all"))
                steps = [f.step for f in streams[e]]
                check(steps == [0, 4, 8] and [f.index for f in streams[e]] == [0, 1, 2],
                      f"{dim}D stream {e}: steps {steps}")
                check(s.info().diagnostics.step == 8,
                      f"{dim}D stream {e}: GetSession step {s.info().diagnostics.step} after it")
            for k in range(3):
                compare_encodings({e: streams[e][k] for e in encodings}, facts, "all",
                                  f"{dim}D stream frame {k}")
            moved = np.abs(streams["float32"][2].position - streams["float32"][0].position).max()
            check(moved > 0, f"{dim}D stream: nothing moved in 8 steps")
            check(frames["float32"].header.payload_bytes > 4096,
                  "frames too small to need several 1 KiB chunks")

            # Broken chunk sequences of a real frame are refused, never decoded.
            from sph.v1 import simulation_service_pb2 as pb
            chunks = [m.chunk for m in client.stub.GetFrame(pb.GetFrameRequest(
                name=s.name, frame=sphclient.frame_options(fields)))]
            check(len(chunks) > 2, f"{len(chunks)} chunks")
            whole = sphclient.FrameAssembler()
            got = [whole.add(c) for c in chunks]
            check(got[-1] is not None and all(g is None for g in got[:-1]),
                  "the assembler did not give the frame on its last chunk alone")
            short_header = pb.FrameChunk()
            short_header.CopyFrom(chunks[0])
            short_header.header.blocks[1].length -= 4
            for name, seq in (("a chunk left out", chunks[:1] + chunks[2:]),
                              ("a chunk twice", chunks[:2] + chunks[1:]),
                              ("the last chunk missing", chunks[:-1] + chunks[:1]),
                              ("chunks swapped", [chunks[0], chunks[2], chunks[1]] + chunks[3:]),
                              ("no chunk 0", chunks[1:]),
                              ("a block length that disagrees", [short_header] + chunks[1:])):
                a = sphclient.FrameAssembler()
                try:
                    out = [a.add(c) for c in seq]
                    check(False, f"assembler took {name}: {out[-1]!r}")
                except sphclient.FrameError:
                    pass


def test_sessions_and_probes(sphclient, client):
    path = os.path.join(REPO, "scenes", "dam_break_2d.json")
    with open(path) as f:
        as_dict = json.load(f)
    a = client.create_session(path, session_id="from-file")
    b = client.create_session(as_dict)
    c = client.create_session(json.dumps(as_dict))
    check(a.name == "sessions/from-file", f"session_id gave {a.name}")
    facts = [x.info().facts for x in (a, b, c)]
    check(facts[0] == facts[1] == facts[2] and facts[0].num_fluid == 5000,
          f"file, dict and JSON text compiled differently: {[f.num_fluid for f in facts]}")
    names = {x.name for x in client.list_sessions()}
    check({a.name, b.name, c.name} <= names, f"list_sessions: {names}")
    check(client.session("from-file").info().name == a.name, "a bare id is not the session")
    for x in (a, b, c):
        x.delete()

    # Probes: every 5 steps from step 0; the global ones equal the diagnostics.
    with client.create_session(scene_2d()) as s:
        r = s.step(steps=20)
        check(r.steps_taken == 20 and r.diagnostics.step == 20, f"step: {r.steps_taken}")
        d = s.info().diagnostics
        check(d.step == 20 and d.time > 0, f"GetSession after 20 steps: step {d.step}")
        p = s.probes()
        check(p.names == ["kinetic_energy", "max_density_error", "front"], f"names {p.names}")
        check(list(p.steps) == [0, 5, 10, 15, 20] and p.values.shape == (5, 3) and
              p.steps.dtype == np.int64 and p.values.dtype == np.float64,
              f"probes: steps {list(p.steps)}, values {p.values.shape}")
        check(np.all(np.diff(p.times) > 0) and p.times[0] == 0, f"probe times {p.times}")
        check(p["kinetic_energy"][-1] == d.kinetic_energy and
              p["max_density_error"][-1] == d.max_density_error,
              f"probes at step 20 {p.values[-1]} != diagnostics {d.kinetic_energy}, "
              f"{d.max_density_error}")
        frame = s.frame(fields=["position"])
        check(p["front"][-1] == np.float32(frame.position[:, 0].max()) or
              abs(p["front"][-1] - frame.position[:, 0].max()) < 1e-6,
              f"front probe {p['front'][-1]} != max x {frame.position[:, 0].max()}")
        later = s.probes(since_sample=3)
        check(later.first_sample == 3 and list(later.steps) == [15, 20],
              f"probes since 3: {later.first_sample}, {list(later.steps)}")
        streamed = list(s.stream(every_steps=5, max_frames=3, fields=["position"]))
        got = [list(f.probes.steps) for f in streamed]
        check(got[1:] == [[25], [30]], f"probes carried by the frames: {got}")

        # Checkpoint, restore (streamed and whole), fork: each steps on bit for bit.
        data = s.checkpoint(os.path.join(WORK, "s.ckpt"))
        check(len(data) > 1000 and open(os.path.join(WORK, "s.ckpt"), "rb").read() == data,
              f"checkpoint of {len(data)} bytes")
        copies = [client.restore(data), client.restore(os.path.join(WORK, "s.ckpt")),
                  client.create_session(checkpoint=data), s.fork(session_id="branch")]
        check(copies[3].name == "sessions/branch", f"fork named {copies[3].name}")
        s.step(steps=7)
        want = s.frame(fields=["position", "velocity"])
        for x in copies:
            check(x.info().diagnostics.step == 30, f"{x.name} starts at step "
                  f"{x.info().diagnostics.step}")
            x.step(steps=7)
            f = x.frame(fields=["position", "velocity"])
            check(np.array_equal(f.position, want.position) and
                  np.array_equal(f.velocity, want.velocity), f"{x.name} left the original's run")
            x.delete()
    try:
        s.info()
        check(False, "the session is still there after its with block")
    except sphclient.NotFound as e:
        check(e.code.name == "NOT_FOUND" and e.field is None, f"NotFound: {e.code} {e.field}")


def test_errors(sphclient, client):
    import grpc

    def raises(fn, cls, code, field, message_start):
        try:
            fn()
            check(False, f"no exception, expected {code} {field}")
        except sphclient.SphError as e:
            check(type(e) is cls and isinstance(e, sphclient.SphError),
                  f"{type(e).__name__}, expected {cls.__name__}")
            check(e.code == getattr(grpc.StatusCode, code), f"code {e.code}, expected {code}")
            check(e.field == field, f"field {e.field!r}, expected {field!r} ({e.message})")
            check(e.message.startswith(message_start), f"message {e.message!r}")
            check(code in str(e), f"str(e) without its code: {e}")

    bad = scene_2d()
    bad["fluid"]["equation_of_state"]["tait"]["sound_speed"] = -5
    raises(lambda: client.create_session(bad), sphclient.InvalidArgument, "INVALID_ARGUMENT",
           "fluid.equation_of_state.tait.sound_speed",
           "fluid.equation_of_state.tait.sound_speed: must be >= 0")
    bad = scene_2d()
    bad["probes"][0]["kind"] = {}
    raises(lambda: client.create_session(bad), sphclient.InvalidArgument, "INVALID_ARGUMENT",
           "probes[0].kind", "probes[0].kind: name one of pressure")
    bad = scene_2d()
    bad["fluid"]["viscosity"]["artificial"]["alhpa"] = 1
    raises(lambda: client.create_session(bad), sphclient.InvalidArgument, "INVALID_ARGUMENT",
           "fluid.viscosity.artificial.alhpa", "fluid.viscosity.artificial.alhpa: ")
    bad = scene_2d()
    bad["kernel"] = "KERNEL_NONE"
    raises(lambda: client.create_session(bad), sphclient.InvalidArgument, "INVALID_ARGUMENT",
           "kernel", "kernel: Invalid enum value KERNEL_NONE")
    try:
        client.create_session(bad)
    except sphclient.InvalidArgument as e:
        check("Valid: KERNEL_CUBIC_SPLINE, " in e.message, f"no valid values in {e.message}")
    raises(lambda: client.create_session('{"dimension": 2,, }'), sphclient.InvalidArgument,
           "INVALID_ARGUMENT", None, "scene: Failed to load JSON")
    raises(lambda: client.session("nope").step(steps=1), sphclient.NotFound, "NOT_FOUND", None,
           "session sessions/nope not found")
    with client.create_session(scene_2d(probes=False)) as s:
        raises(lambda: s.step(steps=-1), sphclient.InvalidArgument, "INVALID_ARGUMENT", "steps",
               "steps: ")
        raises(lambda: s.frame(encoding="float8"), sphclient.InvalidArgument, "INVALID_ARGUMENT",
               "frame.encoding", "frame.encoding: unknown encoding 'float8'; one of float32, "
               "float16, quantized16")
        raises(lambda: client.create_session(scene_2d(), session_id=s.name[len("sessions/"):]),
               sphclient.AlreadyExists, "ALREADY_EXISTS", None, "session ")
    # A run 40x past its time-step limit diverges: the stream ends with the diagnosis, stepping
    # on is FAILED_PRECONDITION with it, and reset clears it.
    wild = scene_2d(probes=False)
    wild["time_step"] = {"fixed": {"dt": 0.02}}
    with client.create_session(wild) as s:
        stream = s.stream(every_steps=1, max_frames=100, fields=["position"])
        frames = list(stream)
        check(stream.diagnosis is not None and stream.diagnosis.check != 0 and
              len(frames) < 100, f"diverging stream: {len(frames)} frames, {stream.diagnosis}")
        raises(lambda: s.step(steps=1), sphclient.FailedPrecondition, "FAILED_PRECONDITION",
               None, "session diverged: ")
        check(s.reset().state == 1 and s.info().diagnostics.step == 0, "reset did not clear it")
        latest = list(s.stream(every_steps=1, max_frames=2, latest_only=True))
        # Latest-only may drop frames a slow reader missed (under load it does): what arrives
        # and what it says it missed make up the two frames.
        missed = sum(f.frames_missed for f in latest)
        check(1 <= len(latest) <= 2 and all(f.frames_missed >= 0 for f in latest) and
              len(latest) + missed == 2,
              f"latest-only stream: {len(latest)} frames, {missed} missed")
    try:
        client.create_session(os.path.join(WORK, "missing.json"))
        check(False, "a missing scene file raised nothing")
    except FileNotFoundError:
        pass
    # Nobody listening: Unavailable, with the hint.
    t0 = time.monotonic()
    try:
        sphclient.connect("127.0.0.1:1", timeout=1)
        check(False, "connected to port 1")
    except sphclient.Unavailable as e:
        check("is sphd running" in str(e) and e.code.name == "UNAVAILABLE", f"{e}")
    check(time.monotonic() - t0 < 10, "connect did not honour its timeout")


def test_save(sphclient, client):
    """save(): on disk now with a state directory; FailedPrecondition without one."""
    with client.create_session(scene_2d(probes=False)) as s:
        try:
            s.save()
            check(False, "save without a state directory raised nothing")
        except sphclient.FailedPrecondition as e:
            check("--state_dir" in e.message, f"save without a state directory: {e.message}")
    state = os.path.join(WORK, "state")
    server = Sphd("--state_dir", state)
    try:
        with sphclient.connect(server.address) as c:
            with c.create_session(scene_2d(probes=False)) as s:
                s.step(steps=6)
                r = s.save()
                check(r.written and r.step == 6 and r.name == s.name and
                      os.path.getsize(r.path) == r.bytes and r.path.startswith(state),
                      f"save: {r}")
                again = s.save()
                check(not again.written and again.step == 6, f"save again: {again}")
    finally:
        server.stop()


def test_tls_and_token(sphclient):
    secrets = os.path.join(WORK, "secrets")
    subprocess.run(["bash", os.path.join(REPO, "deploy", "dev_secrets.sh"), secrets], check=True,
                   capture_output=True)
    server = Sphd("--tls_cert_file", os.path.join(secrets, "sphd_tls_cert"),
                  "--tls_key_file", os.path.join(secrets, "sphd_tls_key"),
                  "--auth_token_file", os.path.join(secrets, "sphd_token"))
    try:
        ca = os.path.join(secrets, "sphd_tls_ca")
        with sphclient.connect(server.address, root_cert=ca,
                               token_file=os.path.join(secrets, "sphd_token")) as c:
            check(c.server_info().auth_required, "auth_required is off")
            with c.create_session(scene_2d(probes=False)) as s:
                s.step(steps=2)
                check(s.frame().step == 2, "no frame over TLS with the token")
        with sphclient.connect(server.address, root_cert=open(ca, "rb").read(),
                               token="wrong") as c:
            check(c.health() == "SERVING", "health needs no token")
            try:
                c.list_sessions()
                check(False, "a wrong token was accepted")
            except sphclient.Unauthenticated as e:
                check(e.code.name == "UNAUTHENTICATED", f"{e.code}")
        try:
            sphclient.connect(server.address, timeout=2)  # plaintext to a TLS port
            check(False, "a plaintext channel connected to the TLS server")
        except sphclient.Unavailable:
            pass
    finally:
        server.stop()


def test_plot(sphclient, client):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.image
    import matplotlib.pyplot as plt
    for scene in (scene_2d(probes=False), scene_3d()):
        with client.create_session(scene) as s:
            s.step(steps=5)
            frame = s.frame()
            ax = sphclient.plot_frame(frame, color_by="pressure")
            png = os.path.join(WORK, f"frame{frame.dimension}d.png")
            ax.figure.savefig(png, dpi=60)
            labels = [a.get_ylabel() for a in ax.figure.axes]
            check("pressure [Pa]" in labels, f"{frame.dimension}D colour bar labels {labels}")
            check(ax.get_title().startswith("t = ") and "step 5" in ax.get_title(),
                  f"title {ax.get_title()!r}")
            check(frame.dimension == 2 or hasattr(ax, "zaxis"), "3D drawn flat")
            plt.close(ax.figure)
            check(open(png, "rb").read(8) == b"\x89PNG\r\n\x1a\n", f"{png} is not a PNG")
            img = matplotlib.image.imread(png)
            colours = len(np.unique(img.reshape(-1, img.shape[-1]), axis=0))
            check(colours > 20, f"{png}: {colours} colours, no coloured particles drawn")
            ax = frame.plot(color_by="velocity", vmin=0, vmax=1)
            check("speed [m/s]" in [a.get_ylabel() for a in ax.figure.axes], "speed label")
            plt.close(ax.figure)
            try:
                s.frame(fields=["position"]).plot(color_by="density")
                check(False, "colour by a field the frame lacks drew something")
            except ValueError:
                pass


def test_readme_and_example(src, server):
    """The README's quick start and the example client, in a venv made as the docs say."""
    venv = os.path.join(WORK, "venv")
    subprocess.run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", venv],
                   check=True)
    py = os.path.join(venv, "bin", "python3")
    env = dict(os.environ, SPH_PROTO_DIR=os.path.join(REPO, "proto"), MPLBACKEND="Agg")
    r = subprocess.run([py, "-m", "pip", "install", "--no-index", "--no-cache-dir",
                        "--no-build-isolation", src],
                       env=env, capture_output=True, text=True)
    check(r.returncode == 0, f"pip install into a venv: {r.stdout}{r.stderr}")
    readme = open(os.path.join(REPO, "README.md")).read()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    quick = [b for b in blocks if "import sphclient" in b]
    check(len(quick) == 1, f"{len(quick)} sphclient quick starts in README.md")
    if quick:
        code = quick[0].replace("127.0.0.1:50051", server.address)
        check(len(quick[0].strip().splitlines()) <= 5, "the quick start is over five lines")
        r = subprocess.run([py, "-c", code], cwd=REPO, env=env, capture_output=True, text=True,
                           timeout=300)
        check(r.returncode == 0 and "(5000, 2)" in r.stdout,
              f"README quick start: rc {r.returncode}: {r.stdout}{r.stderr}")
    example = os.path.join(REPO, "client", "python", "examples", "dam_break_front.py")
    png = os.path.join(WORK, "example.png")
    r = subprocess.run([py, example, "--server", server.address, "--until", "0.1", "--every",
                        "0.05", "--png", png], env=env, capture_output=True, text=True,
                       timeout=300)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("t = ")]
    check(r.returncode == 0 and len(lines) == 3 and os.path.getsize(png) > 1000,
          f"example: rc {r.returncode}, {len(lines)} frames: {r.stdout}{r.stderr}")
    r = subprocess.run([py, example, "--server", "127.0.0.1:1"], env=env, capture_output=True,
                       text=True, timeout=60)
    check(r.returncode == 1 and "is sphd running" in r.stderr and "Traceback" not in r.stderr,
          f"example without a server: rc {r.returncode}: {r.stderr}")


def main():
    src = install()
    import sphclient
    check(sphclient.__file__.startswith(WORK), f"imported {sphclient.__file__}, not the install")
    server = Sphd("--frame_chunk_bytes", "1024")
    try:
        client = sphclient.connect(server.address)
        check(client.health() == "SERVING", "health")
        for test in (test_frames, test_sessions_and_probes, test_errors, test_save, test_plot):
            print(f"-- {test.__name__}", flush=True)
            test(sphclient, client)
        print("-- test_tls_and_token", flush=True)
        test_tls_and_token(sphclient)
        print("-- test_readme_and_example", flush=True)
        test_readme_and_example(src, server)
        check(client.list_sessions() == [], f"sessions left: {client.list_sessions()}")
    finally:
        server.stop()
    if failures:
        print(f"{len(failures)} checks failed; sphd log: {WORK}/sphd.log")
        return 1
    shutil.rmtree(WORK, ignore_errors=True)
    print("sphclient_test: all checks hold")
    return 0


if __name__ == "__main__":
    sys.exit(main())
