#!/usr/bin/python3
"""Surfaces through sphclient (client/python), pip-installed offline, against the real sphd,
checked against what sphctl writes of the same state (read back by VTK's own readers).

3D: a free cube of fluid; Session.frame(surface=True) in float32, float16 and quantized16,
through 1 KiB chunks: the same vertex and triangle counts as sphctl's surface_*.vtp, float32
vertices equal to its points and faces to its polygons, the volume (Surface.volume()) equal to
vtkMassProperties' within round-off and N dx^3 within 3 %; f16 and q16 within their rounding of
f32; omit_particles; a stream of surfaces. 2D: the elliptical drop's closed polylines, their
area equal to the area of sphctl's polylines. Bad parameters: InvalidArgument naming the field.
Then a mutation fuzz of the Python decoder on the real surface frames: every mutated header,
payload or chunk sequence is decoded consistently or refused with FrameError, nothing else.
Prints the decode time per mesh.

usage: sphclient_surface_test.py SPHD SPHCTL REPO_ROOT
"""
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkFiltersCore import vtkMassProperties, vtkTriangleFilter
from vtkmodules.vtkIOPLY import vtkPLYReader
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

SPHD, SPHCTL, REPO = sys.argv[1], sys.argv[2], os.path.abspath(sys.argv[3])
WORK = tempfile.mkdtemp(prefix="sphclient-surface-test-")
failures = []
passed = 0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print(f"FAIL: {what}", flush=True)


def install():
    """pip install of a copy of client/python, offline (as sphclient_test does)."""
    src = os.path.join(WORK, "src")
    shutil.copytree(os.path.join(REPO, "client", "python"), src,
                    ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    site = os.path.join(WORK, "site")
    env = dict(os.environ, SPH_PROTO_DIR=os.path.join(REPO, "proto"))
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index",
                        "--no-cache-dir", "--no-build-isolation", "--target", site, src],
                       env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    sys.path.insert(0, site)


class Sphd:
    def __init__(self, *args):
        self.port_file = os.path.join(WORK, f"port-{time.time_ns()}")
        self.log = open(os.path.join(WORK, "sphd.log"), "a")
        self.proc = subprocess.Popen([SPHD, "--listen", "127.0.0.1:0", "--port_file",
                                      self.port_file, "--threads_per_session", "2",
                                      "--log_level", "warn", *args],
                                     stdout=self.log, stderr=self.log)
        for _ in range(1000):
            if os.path.exists(self.port_file) and open(self.port_file).read().strip():
                break
            assert self.proc.poll() is None, f"sphd exited with {self.proc.returncode}"
            time.sleep(0.02)
        self.address = "127.0.0.1:" + open(self.port_file).read().strip()

    def stop(self):
        self.proc.terminate()
        return self.proc.wait(timeout=30)


def ctl(server, *args):
    return subprocess.run([SPHCTL, "--server", server.address, *args], capture_output=True,
                          timeout=300)


def read_vtp(path):
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(path)
    reader.Update()
    poly = reader.GetOutput()
    pts = vtk_to_numpy(poly.GetPoints().GetData()) if poly.GetPoints() else np.zeros((0, 3))
    return poly, pts


def cells(vtk_cells, per):
    """A vtkCellArray of cells of `per` points as an (n, per) array."""
    conn = vtk_to_numpy(vtk_cells.GetConnectivityArray())
    return conn.reshape(-1, per)


def vtk_volume(poly):
    tri = vtkTriangleFilter()
    tri.SetInputData(poly)
    tri.Update()
    mass = vtkMassProperties()
    mass.SetInputData(tri.GetOutput())
    mass.Update()
    return mass.GetVolume()


CUBE = {
    "dimension": 3,
    "domain": {"lo": {"x": 0, "y": 0, "z": 0}, "hi": {"x": 1, "y": 1, "z": 1}},
    "particle_spacing": 0.02,
    "gravity": {"x": 0, "y": 0, "z": 0},
    "fluid": {"rest_density": 1000, "equation_of_state": {"tait": {"gamma": 7,
                                                                    "sound_speed": 20}}},
    "walls": {"reflect": {}},
    "fluid_blocks": [{"shape": {"box": {"lo": {"x": 0.3, "y": 0.3, "z": 0.3},
                                        "hi": {"x": 0.7, "y": 0.6, "z": 0.56}}}}],
}


def timed_frame(session, **kwargs):
    """The frame and the seconds its decode took (the chunks fetched first, then assembled)."""
    import sphclient
    from sph.v1 import simulation_service_pb2 as pb
    req = pb.GetFrameRequest(name=session.name, frame=sphclient.frame_options(
        kwargs.get("fields", ("position",)), kwargs.get("encoding", "float32"),
        surface=kwargs.get("surface", True)))
    chunks = [m.chunk for m in session.client.stub.GetFrame(req)]
    t0 = time.perf_counter()
    assembler = sphclient.FrameAssembler()
    frames = [f for f in (assembler.add(c) for c in chunks) if f is not None]
    return frames[0], time.perf_counter() - t0, chunks


def test_3d(client, server):
    import sphclient
    session = client.create_session(CUBE)
    n, dx = 20 * 15 * 13, 0.02
    frames, decode = {}, {}
    for enc in ("float32", "float16", "quantized16"):
        frames[enc] = session.frame(fields=["position"], encoding=enc, surface=True)
        times = [timed_frame(session, encoding=enc)[1] for _ in range(5)]
        decode[enc] = (min(times), float(np.median(times)), max(times))
    f32 = frames["float32"]
    s = f32.surface
    check(isinstance(s, sphclient.Surface), f"frame.surface is {type(s)}")
    check(f32.position.shape == (n, 3), f"positions {f32.position.shape}")
    check(s.vertices.shape == (s.info.num_vertices, 3) and s.vertices.dtype == np.float32,
          f"vertices {s.vertices.shape} {s.vertices.dtype}, header {s.info.num_vertices}")
    check(s.faces.shape == (s.info.num_faces, 3) and s.faces.dtype == np.uint32,
          f"faces {s.faces.shape} {s.faces.dtype}, header {s.info.num_faces}")
    check(s.num_faces > 1000, f"{s.num_faces} triangles")
    check(abs(s.info.voxel_size - 0.5 * dx) < 1e-12, f"voxel size {s.info.voxel_size}")
    # What sphctl writes of the same (unstepped) state.
    out = os.path.join(WORK, "cube.vtp")
    r = ctl(server, "snapshot", session.name, "--surface", "--out", out)
    check(r.returncode == 0, f"sphctl snapshot --surface: {r.stderr.decode()}")
    poly, pts = read_vtp(os.path.join(WORK, "surface_cube.vtp"))
    check(poly.GetNumberOfPoints() == s.num_vertices and poly.GetNumberOfPolys() == s.num_faces,
          f"sphclient {s.num_vertices} vertices / {s.num_faces} triangles, sphctl's vtp "
          f"{poly.GetNumberOfPoints()} / {poly.GetNumberOfPolys()}")
    if poly.GetNumberOfPoints() == s.num_vertices:
        check(np.array_equal(pts.astype(np.float32), s.vertices),
              "float32 vertices differ from sphctl's vtp points")
        polys = cells(poly.GetPolys(), 3)
        check(np.array_equal(polys, s.faces), "faces differ from sphctl's vtp polygons")
    vol, vol_vtk = s.volume(), vtk_volume(poly)
    check(abs(vol / vol_vtk - 1) < 1e-5, f"Surface.volume() {vol} vs vtkMassProperties {vol_vtk}")
    check(abs(vol / (n * dx ** 3) - 1) < 0.03, f"volume {vol} vs N dx^3 {n * dx ** 3}")
    print(f"3D cube: {s.num_vertices} vertices, {s.num_faces} triangles, volume / N dx^3 = "
          f"{vol / (n * dx ** 3):.4f}, vs VTK's {vol / vol_vtk - 1:+.2e}")
    # f16 and q16: the same mesh, vertices within their rounding.
    span = s.vertices.max(axis=0) - s.vertices.min(axis=0)
    for enc, tol in (("float16", np.abs(s.vertices).max() * 2.0 ** -11),
                     ("quantized16", span.max() / 131070 * 1.01 + 1e-7)):
        g = frames[enc].surface
        check(g.vertices.shape == s.vertices.shape and np.array_equal(g.faces, s.faces),
              f"{enc}: {g.vertices.shape}, faces equal {np.array_equal(g.faces, s.faces)}")
        if g.vertices.shape == s.vertices.shape:
            err = float(np.abs(g.vertices - s.vertices).max())
            check(err <= tol, f"{enc}: vertices {err} from float32's, limit {tol}")
            # Each vertex moved by at most err: the volume by at most the area x err.
            bound = s.area() * err * 1.01
            check(abs(g.volume() - vol) <= bound,
                  f"{enc}: volume {g.volume()} vs {vol}, bound {bound}")
        wire = {b.field: b.dtype for b in frames[enc].header.blocks}
        check(wire.get(7) == {"float16": "f16", "quantized16": "u16"}[enc],
              f"{enc}: vertex dtype {wire.get(7)}")
    for enc, (lo, med, hi) in decode.items():
        print(f"decode {enc}: {med * 1e3:.2f} ms median ({lo * 1e3:.2f}-{hi * 1e3:.2f}) for "
              f"{s.num_vertices} vertices, {s.num_faces} triangles and {n} positions, "
              "1 KiB chunks")
    # The surface alone.
    alone = session.frame(fields=["position"], surface={"omit_particles": True})
    check(alone.position is None and alone.num_particles == n and
          alone.surface.num_faces == s.num_faces, f"omit_particles: {alone}")
    # Parameters reach the server: a coarser voxel gives fewer triangles.
    coarse = session.frame(fields=["position"], surface={"voxel": 1.0, "smoothing": 0})
    check(0 < coarse.surface.num_faces < s.num_faces and
          abs(coarse.surface.info.voxel_size - dx) < 1e-12,
          f"voxel=1: {coarse.surface.num_faces} triangles, voxel {coarse.surface.info.voxel_size}")
    # A stream of surfaces, each closed around the fluid.
    got = list(session.stream(every_steps=5, max_frames=3, fields=["position"],
                              encoding="quantized16", surface=True))
    check(len(got) == 3 and all(g.surface is not None and g.surface.num_faces > 1000 for g in got),
          f"stream: {[g.surface for g in got]}")
    check(all(abs(g.surface.volume() / (n * dx ** 3) - 1) < 0.03 for g in got),
          f"stream volumes {[g.surface.volume() for g in got]}")
    # Bad parameters: the server's field, or the client's before anything is sent.
    try:
        session.frame(surface={"voxel": 0.05})
        check(False, "voxel=0.05 accepted")
    except sphclient.InvalidArgument as e:
        check(e.field == "frame.surface.voxel_factor", f"voxel=0.05: field {e.field}: {e}")
    try:
        session.frame(surface={"size": 3})
        check(False, "size=3 accepted")
    except sphclient.InvalidArgument as e:
        check(e.field == "frame.surface" and "voxel" in e.message, f"size=3: {e.field}: {e}")
    check(session.info().facts.num_fluid == n, "the server keeps serving")
    chunks = timed_frame(session, encoding="quantized16", fields=["position", "id"])[2]
    session.delete()
    return chunks


def test_2d(client, server):
    scene = json.load(open(os.path.join(REPO, "scenes", "elliptical_drop.json")))
    dx = 0.05
    scene["particle_spacing"] = dx
    session = client.create_session(scene)
    f = session.frame(fields=["position"], surface=True)
    s = f.surface
    check(s.vertices.shape[1] == 2 and s.faces.shape[1] == 2 and s.num_faces > 50,
          f"2D: {s.vertices.shape}, {s.faces.shape}")
    # Closed loops: every vertex starts one segment and ends one.
    check(np.array_equal(np.sort(s.faces[:, 0]), np.sort(s.faces[:, 1])),
          "2D: the polylines are not closed")
    n = f.num_particles
    area = s.volume()
    check(abs(area / (n * dx * dx) - 1) < 0.03, f"2D area {area} vs N dx^2 {n * dx * dx}")
    out = os.path.join(WORK, "drop.vtp")
    r = ctl(server, "snapshot", session.name, "--surface", "--out", out)
    check(r.returncode == 0, f"sphctl snapshot --surface 2D: {r.stderr.decode()}")
    poly, pts = read_vtp(os.path.join(WORK, "surface_drop.vtp"))
    check(poly.GetNumberOfPoints() == s.num_vertices and poly.GetNumberOfLines() == s.num_faces,
          f"2D: sphclient {s.num_vertices} / {s.num_faces}, sphctl {poly.GetNumberOfPoints()} / "
          f"{poly.GetNumberOfLines()}")
    if poly.GetNumberOfLines() == s.num_faces:
        seg = cells(poly.GetLines(), 2)
        p = pts.astype(np.float64)
        a, b = p[seg[:, 0]], p[seg[:, 1]]
        vtk_area = float((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum() / 2)
        check(abs(area / vtk_area - 1) < 1e-6, f"2D area {area} vs sphctl's {vtk_area}")
        diff = float(np.abs(p[:, :2] - s.vertices).max())
        check(diff == 0, f"2D vertices differ from sphctl's by up to {diff} m")
    print(f"2D drop: {s.num_vertices} vertices, {s.num_faces} segments, area / N dx^2 = "
          f"{area / (n * dx * dx):.4f}")
    session.delete()


def mutate(rng, mutated, field_numbers, ints):
    """One random change to a frame's chunks: a header value, a payload byte or the sequence."""
    h = mutated[0].header
    b = h.blocks[rng.randrange(len(h.blocks))]
    what = rng.randrange(12)
    if what == 0:
        b.rows = rng.choice(ints + (b.rows + 1, b.rows - 1))
    elif what == 1:
        b.length = rng.choice(ints + (b.length + 4, b.length - 2))
    elif what == 2:
        b.offset = rng.choice(ints + (b.offset + 1, b.offset - 4))
    elif what == 3:
        b.dtype = rng.choice(["f32", "f16", "u16", "u8", "u32", "", "f64"])
    elif what == 4:
        b.components = rng.choice((0, 1, 2, 3, 4, -1))
    elif what == 5:
        b.field = rng.choice(field_numbers + [0, 9, 100])
    elif what == 6:
        h.surface.num_vertices = rng.choice(ints + (h.surface.num_vertices - 1,))
    elif what == 7:
        h.surface.num_faces = rng.choice(ints + (h.surface.num_faces + 1,))
    elif what == 8:
        h.ClearField("surface")
    elif what == 9:
        del b.quantization_lo[:]
        b.quantization_hi.append(float(rng.choice(["nan", "inf", "1"])))
    elif what == 10:
        # A payload byte, often in the face block's indices.
        c = mutated[rng.randrange(len(mutated))]
        data = bytearray(c.data)
        if data:
            data[rng.randrange(len(data))] = rng.randrange(256)
            c.data = bytes(data)
    else:
        seq = rng.randrange(3)
        if seq == 0 and len(mutated) > 1:
            del mutated[rng.randrange(1, len(mutated))]
        elif seq == 1:
            mutated.insert(rng.randrange(1, len(mutated) + 1),
                           mutated[rng.randrange(len(mutated))])
        else:
            h.num_chunks = rng.choice((0, 1, h.num_chunks + 1, -1))


def fuzz_decoder(chunks, seconds=20.0):
    """Mutations of a real surface frame's chunks: the decoder gives a Frame whose arrays match
    its header, or FrameError; any other exception is a failure."""
    import sphclient
    from sph.v1 import simulation_service_pb2 as pb
    rng = random.Random(20)
    header = chunks[0].header
    field_numbers = [b.field for b in header.blocks]
    ints = (0, 1, 2, 3, -1, 7, 8, 65535, 2 ** 31 - 1, 2 ** 31, 2 ** 62, -2 ** 63)
    runs, refused, other = 0, 0, []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        mutated = [pb.FrameChunk.FromString(c.SerializeToString()) for c in chunks]
        for _ in range(rng.randint(1, 3)):
            try:
                mutate(rng, mutated, field_numbers, ints)
            except ValueError:
                pass  # a value past int64 (protobuf refuses it): that mutation is skipped
        runs += 1
        assembler = sphclient.FrameAssembler()
        try:
            frames = [f for f in (assembler.add(c) for c in mutated) if f is not None]
        except sphclient.FrameError:
            refused += 1
            continue
        except Exception as e:  # noqa: BLE001 - the point of the test
            other.append(f"{type(e).__name__}: {e}")
            continue
        for f in frames:
            s = f.surface
            if s is None:
                continue
            ok = (s.vertices.shape == (s.info.num_vertices, f.dimension) and
                  s.faces.shape == (s.info.num_faces, f.dimension) and
                  (s.faces.size == 0 or int(s.faces.max()) < s.num_vertices))
            if not ok:
                other.append(f"inconsistent surface {s.vertices.shape} {s.faces.shape} "
                             f"for {s.info}")
    check(not other, f"decoder fuzz: {len(other)} of {runs} runs raised or decoded wrongly: "
          f"{other[:3]}")
    check(refused > runs // 4, f"decoder fuzz: only {refused} of {runs} mutations refused")
    print(f"decoder fuzz: {runs} mutated frames in {seconds:.0f} s, {refused} refused with "
          f"FrameError, {len(other)} otherwise")


def test_example(server):
    """examples/surface_mesh.py on the cube: its PLY files read back by VTK's PLY reader."""
    scene = os.path.join(WORK, "cube.json")
    json.dump(CUBE, open(scene, "w"))
    out = os.path.join(WORK, "example")
    env = dict(os.environ, PYTHONPATH=os.path.join(WORK, "site"))
    r = subprocess.run([sys.executable, os.path.join(REPO, "client", "python", "examples",
                                                     "surface_mesh.py"), scene,
                        "--server", server.address, "--until", "0.002", "--every", "0.001",
                        "--out", out], capture_output=True, text=True, env=env, timeout=300)
    check(r.returncode == 0, f"surface_mesh.py: {r.returncode} {r.stderr}")
    files = sorted(os.listdir(out)) if os.path.isdir(out) else []
    check(files == ["surface_000000.ply", "surface_000001.ply", "surface_000002.ply"],
          f"surface_mesh.py wrote {files}")
    lines = [line for line in r.stdout.splitlines() if line.startswith("t = ")]
    check(len(lines) == 3, f"surface_mesh.py printed {r.stdout!r}")
    for name, line in zip(files, lines):
        reader = vtkPLYReader()
        reader.SetFileName(os.path.join(out, name))
        reader.Update()
        poly = reader.GetOutput()
        faces = int(line.split(" vertices  ")[1].split()[0])
        check(poly.GetNumberOfPolys() == faces > 1000,
              f"{name}: {poly.GetNumberOfPolys()} triangles, the script said {faces}")
        vol = vtk_volume(poly)
        check(abs(vol / (20 * 15 * 13 * 0.02 ** 3) - 1) < 0.03, f"{name}: volume {vol}")
    print("example:", lines[-1] if lines else r.stdout)


def test_memory_limit(estimated_bytes):
    """A surface whose estimated peak passes what --max_session_bytes leaves beside the session
    is RESOURCE_EXHAUSTED naming the limit (GetFrame and StreamFrames); a coarser voxel fits;
    the server keeps serving."""
    import sphclient
    server = Sphd("--max_session_bytes", str(estimated_bytes + (2 << 20)))
    try:
        client = sphclient.connect(server.address)
        session = client.create_session(CUBE)
        for what, call in (("GetFrame", lambda: session.frame(surface=True)),
                           ("StreamFrames", lambda: list(session.stream(
                               every_steps=1, max_frames=2, surface=True)))):
            try:
                call()
                check(False, f"{what}: a surface over the limit was made")
            except sphclient.ResourceExhausted as e:
                check("max_session_bytes" in e.message and "3900 fluid particles" in e.message and
                      "voxel_factor 0.5" in e.message, f"{what}: {e.message}")
                print(f"{what} over the limit: {e.message}")
        coarse = session.frame(fields=["position"], surface={"voxel": 1.0})
        check(coarse.surface.num_faces > 100, f"voxel=1 fits: {coarse.surface}")
        check(session.info().facts.num_fluid == 3900, "the server keeps serving")
        client.close()
    finally:
        check(server.stop() == 0, "sphd (limited) exits 0")


def main():
    install()
    import sphclient
    server = Sphd("--frame_chunk_bytes", "1024")
    try:
        client = sphclient.connect(server.address)
        chunks = test_3d(client, server)
        test_2d(client, server)
        test_example(server)
        cube = client.create_session(CUBE)
        estimated = cube.info().facts.estimated_bytes
        cube.delete()
        fuzz_decoder(chunks)
        client.close()
    finally:
        rc = server.stop()
    check(rc == 0, f"sphd exit {rc}")
    test_memory_limit(estimated)
    print(f"{passed} checks passed, {len(failures)} failed")
    if failures:
        sys.exit(1)
    shutil.rmtree(WORK, ignore_errors=True)


if __name__ == "__main__":
    main()
