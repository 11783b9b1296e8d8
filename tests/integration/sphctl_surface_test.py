#!/usr/bin/python3
"""Surfaces through the real sphd and sphctl (docs/surfaces.md), read back by VTK's own readers
(Debian's python3-vtk9).

2D: the elliptical drop (scenes/elliptical_drop.json at dx = 0.05) streamed with --surface: the
surface files beside the frames, their own surfaces.pvd series, each a set of closed polylines
around the area the particles fill (N dx^2, within 3 %) and within half a spacing of the exact
shape (Monaghan 1994's ellipse; the run's own error included) at t = 0 and t = 0.0038 s; at
t = 0.0076 s, where the particles are twice as far apart along the drop as across it, within
8 % and 1.5 spacings.
3D: a free cube of fluid away from the walls, as vtp, ply and obj: closed (no boundary or
non-manifold edges, vtkFeatureEdges) and enclosing N dx^3 within 3 % (vtkMassProperties).
Bad requests: exit codes and messages naming the field; the server keeps serving.

usage: sphctl_surface_test.py SPHD SPHCTL SCENES_DIR REFDATA_CSV
"""
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkFiltersCore import vtkFeatureEdges, vtkMassProperties, vtkTriangleFilter
from vtkmodules.vtkIOGeometry import vtkOBJReader
from vtkmodules.vtkIOPLY import vtkPLYReader
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

SPHD, SPHCTL, SCENES, REFDATA = sys.argv[1:5]
WORK = tempfile.mkdtemp(prefix="sphctl-surface-test-")
failures = []
passed = 0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print("FAIL:", what, file=sys.stderr)


class Server:
    def __init__(self):
        self.port_file = os.path.join(WORK, "port")
        self.log = open(os.path.join(WORK, "sphd.log"), "a")
        self.proc = subprocess.Popen([SPHD, "--listen", "127.0.0.1:0", "--port_file",
                                      self.port_file, "--threads_per_session", "2"],
                                     stdout=self.log, stderr=self.log)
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
                          timeout=300)


def read(path):
    ext = os.path.splitext(path)[1]
    reader = {".vtp": vtkXMLPolyDataReader, ".ply": vtkPLYReader, ".obj": vtkOBJReader}[ext]()
    reader.SetFileName(path)
    reader.Update()
    return reader.GetOutput()


def lines_of(poly):
    """The 2D polyline's segments as an (m, 2) array of point indices."""
    conn = vtk_to_numpy(poly.GetLines().GetConnectivityArray())
    return conn.reshape(-1, 2)


def closed_loops(segments, num_points):
    """Every point starts exactly one segment and ends exactly one."""
    starts = np.bincount(segments[:, 0], minlength=num_points)
    ends = np.bincount(segments[:, 1], minlength=num_points)
    return bool(np.all(starts == 1) and np.all(ends == 1))


def shoelace(points, segments):
    a, b = points[segments[:, 0]], points[segments[:, 1]]
    return 0.5 * float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))


def ellipse_distance(points, a, b):
    """|g| / |grad g| for g = (x/a)^2 + (y/b)^2 - 1: the distance to first order."""
    x, y = points[:, 0], points[:, 1]
    g = (x / a) ** 2 + (y / b) ** 2 - 1
    grad = np.hypot(2 * x / a ** 2, 2 * y / b ** 2)
    return np.abs(g) / grad


def ellipse_b(t):
    rows = [l.split(",") for l in open(REFDATA) if l.strip() and not l.startswith("#")]
    header = rows[0]
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    ti, bi = header.index("t_s"), header.index("b_semi_major_m")
    return float(np.interp(t, data[:, ti], data[:, bi]))


def pvd_entries(path):
    return [(float(d.get("timestep")), d.get("file")) for d in ET.parse(path).iter("DataSet")]


def test_2d_drop(server):
    scene = json.load(open(os.path.join(SCENES, "elliptical_drop.json")))
    dx = 0.05
    scene["particle_spacing"] = dx
    path = os.path.join(WORK, "drop.json")
    json.dump(scene, open(path, "w"))
    r = ctl(server, "create", path)
    check(r.returncode == 0, f"create drop: {r.stderr.decode()}")
    name = r.stdout.decode().strip()
    out = os.path.join(WORK, "drop")
    t_end = 0.0076
    r = ctl(server, "stream", name, "--every", str(t_end / 2), "--until", str(t_end), "--surface",
            "--out", out)
    check(r.returncode == 0, f"stream --surface: {r.stderr.decode()}")
    files = sorted(os.listdir(out))
    check(files == ["frame_000000.vtp", "frame_000001.vtp", "frame_000002.vtp", "frames.pvd",
                    "surface_000000.vtp", "surface_000001.vtp", "surface_000002.vtp",
                    "surfaces.pvd"], f"drop files: {files}")
    entries = pvd_entries(os.path.join(out, "surfaces.pvd"))
    check([f for _, f in entries] == ["surface_000000.vtp", "surface_000001.vtp",
                                      "surface_000002.vtp"], f"surfaces.pvd: {entries}")
    check(abs(entries[-1][0] - t_end) < 1e-9, f"surfaces.pvd last time {entries[-1][0]}")
    n = read(os.path.join(out, "frame_000000.vtp")).GetNumberOfPoints()
    for k, t in ((0, 0.0), (1, t_end / 2), (2, t_end)):
        poly = read(os.path.join(out, f"surface_00000{k}.vtp"))
        pts = vtk_to_numpy(poly.GetPoints().GetData()).astype(float)
        seg = lines_of(poly)
        check(poly.GetNumberOfPolys() == 0 and len(seg) > 50, f"drop {k}: {len(seg)} segments")
        check(closed_loops(seg, len(pts)), f"drop {k}: the polyline is not closed")
        check(np.all(pts[:, 2] == 0), f"drop {k}: z != 0")
        area = shoelace(pts, seg)
        # By t_end the particles are 1.94 dx apart along y and 0.51 dx along x; the surface,
        # half an (isotropic) spacing past the outermost ones, then encloses more than they
        # fill (docs/surfaces.md, "Limits"): the strict bounds hold to t_end / 2 (stretch 1.44).
        area_limit, dist_limit = (0.03, 0.5 * dx) if k < 2 else (0.08, 1.5 * dx)
        check(abs(area / (n * dx * dx) - 1) < area_limit, f"drop {k}: area {area} vs N dx^2 "
              f"{n * dx * dx}")
        b = 1.0 if k == 0 else ellipse_b(t)
        d = float(ellipse_distance(pts[:, :2], 1 / b, b).max())
        check(d < dist_limit,
              f"drop {k}: a vertex {d:.4f} m from the exact shape (limit {dist_limit})")
        print(f"drop t = {t}: {len(seg)} segments, area / (N dx^2) = {area / (n * dx * dx):.4f}, "
              f"farthest vertex from the exact shape {d / dx:.3f} dx")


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


def test_3d_cube(server):
    path = os.path.join(WORK, "cube.json")
    json.dump(CUBE, open(path, "w"))
    r = ctl(server, "create", path)
    check(r.returncode == 0, f"create cube: {r.stderr.decode()}")
    name = r.stdout.decode().strip()
    n = 20 * 15 * 13
    v0 = n * 0.02 ** 3
    for fmt in ("vtp", "ply", "obj"):
        out = os.path.join(WORK, f"cube.{fmt}")
        args = ["snapshot", name, "--out", out, "--format", fmt]
        if fmt != "obj":
            args.append("--surface")
        r = ctl(server, *args)
        check(r.returncode == 0, f"snapshot --surface {fmt}: {r.stderr.decode()}")
        surface = out if fmt == "obj" else os.path.join(WORK, f"surface_cube.{fmt}")
        check(os.path.exists(surface), f"{surface} missing")
        if fmt != "obj":
            check(read(out).GetNumberOfPoints() == n, f"{fmt}: the particles' file")
        poly = read(surface)
        tri = vtkTriangleFilter()
        tri.SetInputData(poly)
        tri.Update()
        mass = vtkMassProperties()
        mass.SetInputData(tri.GetOutput())
        mass.Update()
        edges = vtkFeatureEdges()
        edges.SetInputData(poly)
        edges.BoundaryEdgesOn()
        edges.NonManifoldEdgesOn()
        edges.FeatureEdgesOff()
        edges.ManifoldEdgesOff()
        edges.Update()
        check(poly.GetNumberOfPolys() > 1000, f"{fmt}: {poly.GetNumberOfPolys()} triangles")
        check(edges.GetOutput().GetNumberOfCells() == 0,
              f"{fmt}: {edges.GetOutput().GetNumberOfCells()} open or non-manifold edges")
        vol = mass.GetVolume()
        check(abs(vol / v0 - 1) < 0.03, f"{fmt}: volume {vol} vs N dx^3 {v0}")
        print(f"cube {fmt}: {poly.GetNumberOfPolys()} triangles, volume / (N dx^3) = "
              f"{vol / v0:.4f}, open edges {edges.GetOutput().GetNumberOfCells()}")
    # A stream of surfaces alone: no particle files.
    out = os.path.join(WORK, "cube_stream")
    r = ctl(server, "stream", name, "--every-steps", "5", "--frames", "2", "--surface-only",
            "--format", "ply", "--encoding", "q16", "--out", out)
    check(r.returncode == 0, f"stream --surface-only: {r.stderr.decode()}")
    files = sorted(os.listdir(out)) if os.path.isdir(out) else []
    check(files == ["surface_000000.ply", "surface_000001.ply"], f"surface-only files: {files}")
    if files:
        poly = read(os.path.join(out, files[-1]))
        check(poly.GetNumberOfPolys() > 1000, "q16 surface-only ply")


def test_errors(server):
    r = ctl(server, "create", os.path.join(SCENES, "dam_break_2d.json"))
    name = r.stdout.decode().strip()
    out = os.path.join(WORK, "bad")
    r = ctl(server, "snapshot", name, "--surface", "--format", "csv", "--out", out + ".csv")
    check(r.returncode == 2 and b"--surface: surfaces are written as vtp, ply or obj" in r.stderr,
          f"csv surface: {r.returncode} {r.stderr.decode()}")
    r = ctl(server, "snapshot", name, "--surface-params", "voxel=0.05", "--out", out + ".vtp")
    check(r.returncode == 4 and b"frame.surface.voxel_factor: must be in [0.2, 2], got 0.05"
          in r.stderr, f"voxel 0.05: {r.returncode} {r.stderr.decode()}")
    r = ctl(server, "snapshot", name, "--surface-params", "size=3", "--out", out + ".vtp")
    check(r.returncode == 2 and b"unknown parameter 'size'" in r.stderr,
          f"size=3: {r.returncode} {r.stderr.decode()}")
    r = ctl(server, "health")
    check(r.returncode == 0, "the server still serves after bad surface requests")


def main():
    server = Server()
    try:
        test_2d_drop(server)
        test_3d_cube(server)
        test_errors(server)
    finally:
        check(server.stop() == 0, "sphd exits 0 on SIGTERM")
    print(f"sphctl surface: {passed} passed, {len(failures)} failed")
    sys.exit(1 if failures else 0)


main()
