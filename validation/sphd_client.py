"""A private sphd for the validation suite: starts it, generates the Python stubs from the protos,
checks health, restarts it after a crash, and decodes frames into numpy arrays (with the Python
client's decoder, client/python/sphclient/frames.py, loaded from the checkout by its path, so
the suite needs no pip install).

Everything goes through the public gRPC API (proto/sph/v1), exactly as any client would.
"""
import importlib.util
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROTO_DIR = os.path.join(REPO, "proto")


def _load_frame_decoder():
    """sphclient's frames module (numpy only) from the checkout."""
    path = os.path.join(REPO, "client", "python", "sphclient", "frames.py")
    spec = importlib.util.spec_from_file_location("sphclient_frames", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


frames = _load_frame_decoder()


def load_stubs(work_dir):
    """Generates sph.v1 stubs with protoc into work_dir and imports them.

    Returns (grpc, scene_pb2, simulation_service_pb2, simulation_service_pb2_grpc, json_format).
    """
    subprocess.run(["protoc", f"-I{PROTO_DIR}", f"--python_out={work_dir}", f"--grpc_out={work_dir}",
                    "--plugin=protoc-gen-grpc=/usr/bin/grpc_python_plugin",
                    f"{PROTO_DIR}/sph/v1/scene.proto",
                    f"{PROTO_DIR}/sph/v1/simulation_service.proto"], check=True)
    for d in ("sph", "sph/v1"):
        open(os.path.join(work_dir, d, "__init__.py"), "a").close()
    sys.path.insert(0, work_dir)
    import grpc
    from google.protobuf import json_format
    from sph.v1 import scene_pb2, simulation_service_pb2, simulation_service_pb2_grpc
    return grpc, scene_pb2, simulation_service_pb2, simulation_service_pb2_grpc, json_format


class Server:
    """One sphd process on a loopback port, with a stub; restartable after a crash."""

    def __init__(self, sphd, work_dir, threads_per_session=2):
        self.sphd = sphd
        self.work_dir = work_dir
        self.threads = threads_per_session
        self.grpc, self.sc, self.pb, self.rpc, self.json_format = load_stubs(work_dir)
        self.proc = None
        self.log_path = os.path.join(work_dir, "sphd.log")
        self.starts = 0

    def start(self):
        port_file = os.path.join(self.work_dir, f"port{self.starts}")
        self.starts += 1
        log = open(self.log_path, "a")
        self.proc = subprocess.Popen(
            [self.sphd, "--listen", "127.0.0.1:0", "--port_file", port_file,
             "--core_budget", str(self.threads), "--threads_per_session", str(self.threads),
             "--log_level", "warn"],
            stdout=log, stderr=log)
        for _ in range(1000):
            if os.path.exists(port_file) and open(port_file).read().strip():
                break
            if self.proc.poll() is not None:
                raise RuntimeError(f"sphd exited at start with {self.proc.returncode}; see {self.log_path}")
            time.sleep(0.02)
        port = open(port_file).read().strip()
        self.channel = self.grpc.insecure_channel(
            f"127.0.0.1:{port}", options=[("grpc.max_receive_message_length", 8 << 20)])
        self.grpc.channel_ready_future(self.channel).result(timeout=20)
        self.stub = self.rpc.SimulationServiceStub(self.channel)
        self._health = self.channel.unary_unary("/grpc.health.v1.Health/Check",
                                                request_serializer=lambda b: b,
                                                response_deserializer=lambda b: b)
        self.info = self.stub.GetServerInfo(self.pb.GetServerInfoRequest(), timeout=10)

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def healthy(self):
        """True when the process runs and the standard health service answers SERVING."""
        if not self.alive():
            return False
        try:
            return self._health(b"", timeout=5) == b"\x08\x01"
        except self.grpc.RpcError:
            return False

    def restart(self):
        self.stop()
        self.start()

    def stop(self):
        """SIGTERM, then the exit code (None if it had to be killed)."""
        if self.proc is None:
            return None
        rc = self.proc.poll()
        if rc is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                rc = self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                rc = None
        self.proc = None
        try:
            self.channel.close()
        except Exception:  # noqa: BLE001 - closing a channel to a dead server may raise anything
            pass
        return rc

    def scene_from_dict(self, scene):
        """A JSON-format scene dict (as in scenes/*.json) as an sph.v1.Scene."""
        return self.json_format.ParseDict(scene, self.sc.Scene())

    def get_frame(self, name, fields, timeout=60):
        """The session's current state: (header, {field enum: float64 array (n, components)}).

        Floats are requested as float32 (positions keep ~1e-7 relative precision).
        """
        req = self.pb.GetFrameRequest(
            name=name, frame=self.pb.FrameRequestOptions(fields=fields, encoding=self.pb.ENCODING_FLOAT32))
        header, payload = None, bytearray()
        for msg in self.stub.GetFrame(req, timeout=timeout):
            if msg.chunk.chunk_index == 0:
                header = msg.chunk.header
            payload += msg.chunk.data
        assert header is not None and len(payload) == header.payload_bytes
        blocks = frames.decode_blocks(header, bytes(payload))  # checks the header's layout
        return header, {field: a.astype(np.float64) for field, a in blocks.items()}


def new_work_dir():
    return tempfile.mkdtemp(prefix="sph-validation-")
