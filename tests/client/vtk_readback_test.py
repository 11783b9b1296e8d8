#!/usr/bin/python3
"""Reads write_sample_frames' output back with VTK's own readers (Debian's python3-vtk9).

Usage: vtk_readback_test.py PATH/TO/write_sample_frames

The known frames (see write_sample_frames.cc) are rebuilt here with numpy and compared exactly:
the .vtp files through vtkXMLPolyDataReader, the .pvd collection, the .ply through
vtkPLYReader, the .png through vtkPNGReader, plus the .csv and the raw .sphf stream parsed
directly against their documented layouts. Prints "vtk readback: N passed, M failed" and exits
non-zero on any failure.
"""

import csv
import os
import struct
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import VTK_FLOAT, VTK_UNSIGNED_CHAR, VTK_UNSIGNED_INT
from vtkmodules.vtkIOImage import vtkPNGReader
from vtkmodules.vtkIOPLY import vtkPLYReader
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

passed = 0
failed = 0


def check(name, ok, detail=""):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print(f"FAIL {name}" + (f": {detail}" if detail else ""))


def same(name, got, want):
    got = np.asarray(got)
    want = np.asarray(want)
    ok = got.shape == want.shape and np.array_equal(got, want)
    check(name, ok, "" if ok else f"got {got.tolist()!r}, want {want.tolist()!r}")


def frame_2d():
    """5 x 4 lattice, p = j * 5 + i."""
    f = {"dim": 2, "step": 0, "time": 0.0}
    pos, vel, rho, p_, kind, ids = [], [], [], [], [], []
    for j in range(4):
        for i in range(5):
            p = j * 5 + i
            pos.append((0.0625 + 0.125 * i, 0.0625 + 0.125 * j))
            vel.append((i, -j))
            rho.append(1000 + p)
            p_.append(10 * p)
            kind.append(0)
            ids.append(p)
    f.update(position=np.array(pos, np.float32), velocity=np.array(vel, np.float32),
             density=np.array(rho, np.float32), pressure=np.array(p_, np.float32),
             kind=np.array(kind, np.uint8), id=np.array(ids, np.uint32))
    return f


def frame_3d():
    """3 x 3 x 2 lattice, p = (k * 3 + j) * 3 + i; no pressure, no kind."""
    f = {"dim": 3, "step": 100, "time": 0.25}
    pos, vel, rho, ids = [], [], [], []
    for k in range(2):
        for j in range(3):
            for i in range(3):
                p = (k * 3 + j) * 3 + i
                pos.append((0.25 + 0.5 * i, 0.25 + 0.5 * j, 0.25 + 0.5 * k))
                vel.append((i, j, -k))
                rho.append(990 + p)
                ids.append(100 + p)
    f.update(position=np.array(pos, np.float32), velocity=np.array(vel, np.float32),
             density=np.array(rho, np.float32), pressure=None, kind=None,
             id=np.array(ids, np.uint32))
    return f


def as3(a):
    """n x dim -> n x 3 with zeros, as the .vtp and .ply files store vectors."""
    if a.shape[1] == 3:
        return a
    return np.hstack([a, np.zeros((a.shape[0], 1), a.dtype)])


SCALARS = ("density", "pressure", "kind", "id")


def present(f):
    return [k for k in ("velocity",) + SCALARS if f[k] is not None]


class ErrorCounter:
    """Counts the ErrorEvents a reader raises (VTK reports bad input that way, not by raising)."""

    def __init__(self, reader):
        self.count = 0
        reader.AddObserver("ErrorEvent", self)

    def __call__(self, caller, event):
        self.count += 1


def read_vtp(path):
    r = vtkXMLPolyDataReader()
    errors = ErrorCounter(r)
    r.SetFileName(path)
    r.Update()
    return errors, r.GetOutput()


def check_vtp(tag, path, f):
    errors, pd = read_vtp(path)
    check(f"{tag}: no read errors", errors.count == 0, f"{errors.count} errors")
    n = len(f["id"])
    check(f"{tag}: number of points", pd.GetNumberOfPoints() == n, str(pd.GetNumberOfPoints()))
    check(f"{tag}: number of verts", pd.GetNumberOfVerts() == n, str(pd.GetNumberOfVerts()))
    if pd.GetNumberOfPoints() != n:
        return
    points = pd.GetPoints().GetData()
    check(f"{tag}: points are float32", points.GetDataType() == VTK_FLOAT)
    same(f"{tag}: positions", vtk_to_numpy(points), as3(f["position"]))
    # Each vertex cell holds its own point.
    conn = vtk_to_numpy(pd.GetVerts().GetConnectivityArray())
    offs = vtk_to_numpy(pd.GetVerts().GetOffsetsArray())
    same(f"{tag}: vert connectivity", conn, np.arange(n))
    same(f"{tag}: vert offsets", offs, np.arange(n + 1))
    point_data = pd.GetPointData()
    names = sorted(point_data.GetArrayName(k) for k in range(point_data.GetNumberOfArrays()))
    same(f"{tag}: point data arrays", names, sorted(present(f)))
    for name in present(f):
        arr = point_data.GetArray(name)
        if arr is None:
            continue
        want = as3(f[name]) if name == "velocity" else f[name]
        same(f"{tag}: {name} values", vtk_to_numpy(arr), want)
    if f["kind"] is not None:
        check(f"{tag}: kind is UInt8",
              point_data.GetArray("kind").GetDataType() == VTK_UNSIGNED_CHAR)
    check(f"{tag}: id is UInt32", point_data.GetArray("id").GetDataType() == VTK_UNSIGNED_INT)
    field_data = pd.GetFieldData()
    tv = field_data.GetArray("TimeValue")
    step = field_data.GetArray("step")
    check(f"{tag}: TimeValue present", tv is not None)
    check(f"{tag}: step present", step is not None)
    if tv is not None:
        check(f"{tag}: TimeValue", tv.GetNumberOfTuples() == 1 and tv.GetValue(0) == f["time"],
              str(tv.GetValue(0)))
    if step is not None:
        check(f"{tag}: step", step.GetValue(0) == f["step"], str(step.GetValue(0)))


def check_pvd(out_dir, frames):
    # Debian's VTK 9.1 has no PVD reader (vtkPVDReader is ParaView's, and vtkXMLCollectionReader
    # is not built), so the collection is parsed with ElementTree and each referenced file read
    # with vtkXMLPolyDataReader.
    path = os.path.join(out_dir, "run.pvd")
    root = ET.parse(path).getroot()
    check("pvd: VTKFile type Collection",
          root.tag == "VTKFile" and root.get("type") == "Collection")
    datasets = root.findall("./Collection/DataSet")
    same("pvd: timesteps in order", [float(d.get("timestep")) for d in datasets],
         [f["time"] for f in frames])
    same("pvd: files", [d.get("file") for d in datasets], ["frame_000000.vtp", "frame_000001.vtp"])
    for d, f in zip(datasets, frames):
        file = os.path.join(out_dir, d.get("file"))
        check(f"pvd: {d.get('file')} exists", os.path.isfile(file))
        _, pd = read_vtp(file)
        tv = pd.GetFieldData().GetArray("TimeValue")
        check(f"pvd: {d.get('file')} TimeValue matches timestep",
              tv is not None and tv.GetValue(0) == float(d.get("timestep")))


def check_ply(tag, path, f):
    r = vtkPLYReader()
    check(f"{tag}: vtkPLYReader can read it", r.CanReadFile(path) != 0)
    r.SetFileName(path)
    r.Update()
    pd = r.GetOutput()
    n = len(f["id"])
    check(f"{tag}: number of points", pd.GetNumberOfPoints() == n, str(pd.GetNumberOfPoints()))
    if pd.GetNumberOfPoints() == n:
        same(f"{tag}: positions", vtk_to_numpy(pd.GetPoints().GetData()), as3(f["position"]))
    with open(path, "rb") as fh:
        data = fh.read()
    header = data[: data.index(b"end_header\n")].decode().splitlines()
    check(f"{tag}: comment line", f"comment sphd frame step {f['step']} time" in "\n".join(header))
    props = [line.split()[-1] for line in header if line.startswith("property")]
    want_props = ["x", "y", "z", "vx", "vy", "vz"] + [k for k in SCALARS if f[k] is not None]
    same(f"{tag}: properties", props, want_props)


def check_png(tag, path):
    r = vtkPNGReader()
    check(f"{tag}: vtkPNGReader can read it", r.CanReadFile(path) != 0)
    r.SetFileName(path)
    r.Update()
    img = r.GetOutput()
    same(f"{tag}: dimensions", list(img.GetDimensions()), [800, 600, 1])
    scalars = img.GetPointData().GetScalars()
    check(f"{tag}: RGB", scalars is not None and scalars.GetNumberOfComponents() == 3)
    if scalars is None:
        return
    px = vtk_to_numpy(scalars).reshape(-1, scalars.GetNumberOfComponents())
    colours = np.unique(px, axis=0)
    check(f"{tag}: not blank", len(colours) > 2, f"{len(colours)} colours")
    non_white = np.count_nonzero(np.any(px != 255, axis=1))
    check(f"{tag}: particles drawn", non_white > 0.05 * len(px), f"{non_white} non-white pixels")


def check_csv(tag, path, f):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    dim = f["dim"]
    axes = ["x", "y", "z"][:dim]
    want_header = axes + ["v" + a for a in axes] + [k for k in SCALARS if f[k] is not None]
    same(f"{tag}: header", rows[0], want_header)
    check(f"{tag}: rows", len(rows) == len(f["id"]) + 1, str(len(rows)))
    body = np.array(rows[1:], dtype=np.float64)
    same(f"{tag}: positions", body[:, :dim].astype(np.float32), f["position"])
    same(f"{tag}: velocities", body[:, dim:2 * dim].astype(np.float32), f["velocity"])
    same(f"{tag}: ids", body[:, -1].astype(np.uint32), f["id"])


def check_raw(path, frames):
    with open(path, "rb") as fh:
        data = fh.read()
    at = 0
    for k, f in enumerate(frames):
        tag = f"raw frame {k}"
        magic, version, step, time, n, dim, mask = struct.unpack_from("<4sIqdqII", data, at)
        check(f"{tag}: magic/version", magic == b"SPHF" and version == 1)
        want = (f["step"], f["time"], len(f["id"]), f["dim"])
        check(f"{tag}: header", (step, time, n, dim) == want, str((step, time, n, dim)))
        check(f"{tag}: reserved zero", data[at + 40:at + 64] == bytes(24))
        fields = [(1, "position", np.float32, dim), (2, "velocity", np.float32, dim),
                  (3, "density", np.float32, 1), (4, "pressure", np.float32, 1),
                  (5, "kind", np.uint8, 1), (6, "id", np.uint32, 1)]
        want_mask = sum(1 << bit for bit, name, _, _ in fields if f[name] is not None)
        check(f"{tag}: field mask", mask == want_mask, hex(mask))
        at += 64
        for bit, name, dtype, comps in fields:
            if not mask & (1 << bit):
                continue
            size = n * comps * np.dtype(dtype).itemsize
            arr = np.frombuffer(data, dtype=np.dtype(dtype).newbyteorder("<"), count=n * comps,
                                offset=at)
            want = f[name].reshape(-1)
            same(f"{tag}: {name}", arr, want)
            at += (size + 7) // 8 * 8
    check("raw: stream ends after the frames", at == len(data), f"{at} of {len(data)}")


def main():
    if len(sys.argv) != 2:
        print("usage: vtk_readback_test.py PATH/TO/write_sample_frames", file=sys.stderr)
        return 2
    frames = [frame_2d(), frame_3d()]
    with tempfile.TemporaryDirectory(prefix="sph_vtk_readback_") as out_dir:
        proc = subprocess.run([sys.argv[1], out_dir], capture_output=True, text=True)
        check("write_sample_frames exits 0", proc.returncode == 0, proc.stderr.strip())
        if proc.returncode == 0:
            for k, f in enumerate(frames):
                base = os.path.join(out_dir, f"frame_{k:06d}")
                check_vtp(f"vtp {k} ({f['dim']}D)", base + ".vtp", f)
                check_ply(f"ply {k} ({f['dim']}D)", base + ".ply", f)
                check_png(f"png {k} ({f['dim']}D)", base + ".png")
                check_csv(f"csv {k} ({f['dim']}D)", base + ".csv", f)
            check_pvd(out_dir, frames)
            check_raw(os.path.join(out_dir, "frames.sphf"), frames)
            leftovers = [n for n in os.listdir(out_dir) if n.endswith(".tmp")]
            check("no temporary files left", not leftovers, str(leftovers))
    print(f"vtk readback: {passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
