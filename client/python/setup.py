"""Builds sphclient with the sph.v1 stubs generated from the repository's protos.

The stubs (sph/v1/*_pb2.py, *_pb2_grpc.py) are not in git: protoc and gRPC's Python plugin
write them into the build at build time from ../../proto (or $SPH_PROTO_DIR), so they always
match the protos of the checkout, and the protoc that makes them is the one matching Debian's
python3-protobuf. $PROTOC and $GRPC_PYTHON_PLUGIN override the tools.
"""
import os
import re
import shutil
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
PROTOS = ("sph/v1/scene.proto", "sph/v1/simulation_service.proto", "sph/v1/checkpoint.proto")


def proto_dir():
    d = os.environ.get("SPH_PROTO_DIR") or os.path.join(REPO, "proto")
    if not all(os.path.isfile(os.path.join(d, p)) for p in PROTOS):
        raise SystemExit(f"sphclient: the sph.v1 protos are not in {d}; build from the "
                         "repository (pip install ./client/python) or set SPH_PROTO_DIR")
    return d


def version():
    """The project's version, from the top-level CMakeLists.txt (its one source)."""
    try:
        repo = os.path.dirname(proto_dir())
        with open(os.path.join(repo, "CMakeLists.txt"), encoding="utf-8") as f:
            m = re.search(r"project\(sphd VERSION ([0-9.]+)", f.read())
        return m.group(1) if m else "0"
    except OSError:
        return "0"


def tool(env, name):
    path = os.environ.get(env) or shutil.which(name) or f"/usr/bin/{name}"
    if not os.path.isfile(path):
        raise SystemExit(f"sphclient: {name} not found (Debian: protobuf-compiler, "
                         f"protobuf-compiler-grpc); or set ${env}")
    return path


class BuildPyWithStubs(build_py):
    """build_py, then protoc writes the stubs as the top-level package sph.v1 of the build."""

    def run(self):
        super().run()
        src = proto_dir()
        out = self.build_lib
        plugin = tool("GRPC_PYTHON_PLUGIN", "grpc_python_plugin")
        subprocess.run([tool("PROTOC", "protoc"), f"-I{src}", f"--python_out={out}",
                        f"--grpc_out={out}", f"--plugin=protoc-gen-grpc={plugin}",
                        *[os.path.join(src, p) for p in PROTOS]], check=True)
        for d in ("sph", "sph/v1"):
            with open(os.path.join(out, d, "__init__.py"), "a", encoding="utf-8"):
                pass


setup(version=version(), cmdclass={"build_py": BuildPyWithStubs})
