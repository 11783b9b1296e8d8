#!/usr/bin/python3
"""A client of sphd that takes the water's surface, not the particles: runs a scene, streams
its surface meshes (made by sphd, docs/surfaces.md) and writes each one as a binary PLY
(Blender, MeshLab, ParaView), or with --npz as numpy arrays.

    surface_mesh.py SCENE.json [--server HOST:PORT] [--until S] [--every S] [--out DIR]
                    [--voxel F] [--smoothing N] [--npz] [--tls-ca PEM] [--token-file FILE]

Prints one line per frame: time, step, vertices, faces, the enclosed volume (2D: area) against
the particles' N dx^d, sphd's meshing time and this script's decode time. Exit 1 with one line
when sphd refuses or cannot be reached.
"""
import argparse
import os
import sys
import time

import numpy as np

import sphclient


def write_ply(path, surface):
    """Binary little-endian PLY: float vertices (z = 0 in 2D), faces (3D) or edges (2D)."""
    v = surface.vertices.astype("<f4")
    if surface.dimension == 2:
        v = np.column_stack([v, np.zeros(len(v), "<f4")])
    with open(path, "wb") as f:
        element = "face" if surface.dimension == 3 else "edge"
        prop = ("property list uchar uint32 vertex_indices" if surface.dimension == 3
                else "property int vertex1\nproperty int vertex2")
        f.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n"
                 "property float x\nproperty float y\nproperty float z\n"
                 f"element {element} {surface.num_faces}\n{prop}\nend_header\n").encode())
        f.write(v.tobytes())
        if surface.dimension == 3:
            rows = np.zeros(surface.num_faces, dtype=[("n", "u1"), ("i", "<u4", 3)])
            rows["n"], rows["i"] = 3, surface.faces
            f.write(rows.tobytes())
        else:
            f.write(surface.faces.astype("<i4").tobytes())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--server", default="127.0.0.1:50051")
    ap.add_argument("--until", type=float, default=0.2, help="simulated time to reach, s")
    ap.add_argument("--every", type=float, default=0.05, help="a surface every S s")
    ap.add_argument("--out", default="surfaces", help="folder for surface_NNNNNN.ply")
    ap.add_argument("--voxel", type=float, help="voxel edge / particle spacing (default 0.5)")
    ap.add_argument("--smoothing", type=int, help="smoothing iterations (default 3)")
    ap.add_argument("--npz", action="store_true", help="write .npz (vertices, faces) instead")
    ap.add_argument("--tls-ca", help="PEM of the CA of sphd's certificate")
    ap.add_argument("--token-file", help="file holding sphd's bearer token")
    args = ap.parse_args()
    params = {"omit_particles": True}
    if args.voxel is not None:
        params["voxel"] = args.voxel
    if args.smoothing is not None:
        params["smoothing"] = args.smoothing
    os.makedirs(args.out, exist_ok=True)
    try:
        client = sphclient.connect(args.server, root_cert=args.tls_ca, token_file=args.token_file)
        with client, client.create_session(args.scene) as session:
            facts = session.info().facts
            particles = facts.num_fluid * facts.particle_spacing ** facts.dimension
            stream = session.stream(every_time=args.every, until_time=args.until,
                                    surface=params)
            it = iter(stream)
            while True:
                t0 = time.perf_counter()
                frame = next(it, None)  # receiving and decoding; sphd meshes while it steps
                wall = time.perf_counter() - t0
                if frame is None:
                    break
                s = frame.surface
                name = f"surface_{frame.index:06d}." + ("npz" if args.npz else "ply")
                if args.npz:
                    np.savez(os.path.join(args.out, name), vertices=s.vertices, faces=s.faces)
                else:
                    write_ply(os.path.join(args.out, name), s)
                kind = "triangles" if s.dimension == 3 else "segments"
                print(f"t = {frame.time:.3f} s  step {frame.step:5d}  {s.num_vertices} vertices  "
                      f"{s.num_faces} {kind}  volume / N dx^d {s.volume() / particles:.4f}  "
                      f"meshed in {s.info.wall_seconds:.3f} s, received in {wall:.3f} s  "
                      f"-> {name}")
    except sphclient.SphError as e:
        print(f"surface_mesh: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
