#!/usr/bin/python3
"""sphctl against a broken or hostile server: a Python sph.v1 server (Debian's python3-grpcio)
whose replies contradict themselves. Every sphctl decoder must refuse them with exit code 1 and a
message, never crash or read out of bounds (the ASan build of .ci/hardening.sh runs this too).

  GetProbes    more samples than values, steps without times   (sphctl read past the arrays
                                                                 before client/probe_samples.h)
  GetFrame     a block past the payload, a payload shorter than its header says
  StreamFrames a good frame, then a chunk of another frame in the middle of the next one

usage: hostile_server_test.py SPHCTL_BINARY PROTO_DIR
"""
import os
import subprocess
import sys
import tempfile
from concurrent import futures


def main():
    sphctl, proto_dir = sys.argv[1], sys.argv[2]
    work = tempfile.mkdtemp(prefix="sphctl-hostile-")
    subprocess.run(["protoc", f"-I{proto_dir}", f"--python_out={work}", f"--grpc_out={work}",
                    "--plugin=protoc-gen-grpc=/usr/bin/grpc_python_plugin",
                    f"{proto_dir}/sph/v1/scene.proto",
                    f"{proto_dir}/sph/v1/simulation_service.proto"], check=True)
    for d in ("sph", "sph/v1"):
        open(os.path.join(work, d, "__init__.py"), "a").close()
    sys.path.insert(0, work)
    import grpc
    from sph.v1 import simulation_service_pb2 as pb
    from sph.v1 import simulation_service_pb2_grpc as rpc

    mode = {"probes": "", "frame": ""}

    def chunk(frame_index, payload, length=None, num_chunks=1, n=2):
        c = pb.FrameChunk(frame_index=frame_index, chunk_index=0, data=payload)
        h = c.header
        h.frame_index, h.num_particles, h.dimension = frame_index, n, 2
        h.num_chunks = num_chunks
        b = h.blocks.add(field=pb.FIELD_POSITION, dtype="f32", components=2, offset=0,
                         length=16 if length is None else length)
        h.payload_bytes = b.length
        return c

    class Hostile(rpc.SimulationServiceServicer):
        def GetSession(self, request, context):
            s = pb.Session(name=request.name)
            s.scene.dimension = 2
            s.scene.domain.hi.x, s.scene.domain.hi.y = 1, 1
            return pb.GetSessionResponse(session=s)

        def GetProbes(self, request, context):
            if request.since_sample > 0:  # one page: sphctl asks for more after it
                return pb.GetProbesResponse(next_sample=request.since_sample)
            p = pb.ProbeSamples(names=["a", "b", "c"], steps=list(range(50)),
                                times=[0.1 * i for i in range(50)])
            if mode["probes"] == "short_values":
                p.values.extend([1.0, 2.0])
            else:  # times missing
                p.values.extend([1.0] * 150)
                del p.times[10:]
            return pb.GetProbesResponse(samples=p, next_sample=50)

        def GetFrame(self, request, context):
            if mode["frame"] == "block_past_payload":
                c = chunk(0, b"\0" * 16)
                c.header.blocks[0].offset = 1 << 40
                yield pb.GetFrameResponse(chunk=c)
            else:  # the payload is shorter than its header says
                yield pb.GetFrameResponse(chunk=chunk(0, b"\0" * 10))

        def StreamFrames(self, request, context):
            yield pb.StreamFramesResponse(chunk=chunk(0, b"\0" * 16))
            yield pb.StreamFramesResponse(chunk=chunk(1, b"\0" * 8, num_chunks=2))
            yield pb.StreamFramesResponse(chunk=chunk(2, b"\0" * 16))

    server = grpc.server(futures.ThreadPoolExecutor(max_workers=4))
    rpc.add_SimulationServiceServicer_to_server(Hostile(), server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    failures = 0

    def expect_refused(what, args, message):
        nonlocal failures
        r = subprocess.run([sphctl, "--server", f"127.0.0.1:{port}", "--timeout", "20"] + args,
                           cwd=work, capture_output=True, text=True, timeout=60)
        ok = r.returncode == 1 and message in r.stderr
        print(f"{'ok  ' if ok else 'FAIL'} {what}: exit {r.returncode}: {r.stderr.strip()[:300]}")
        failures += not ok

    try:
        mode["probes"] = "short_values"
        expect_refused("probes with 2 values for 50 x 3", ["probes", "sessions/x"],
                       "bad probe samples from the server: probe samples: 2 values, expected 50")
        expect_refused("probes --csv with 2 values", ["probes", "sessions/x", "--csv", "p.csv"],
                       "bad probe samples from the server")
        mode["probes"] = "short_times"
        expect_refused("probes with 10 times for 50 steps", ["probes", "sessions/x"],
                       "50 steps but 10 times")
        mode["frame"] = "block_past_payload"
        expect_refused("snapshot with a block past the payload",
                       ["snapshot", "sessions/x", "--out", "f.vtp"], "bad frame from the server")
        mode["frame"] = "short_payload"
        expect_refused("snapshot with a short payload",
                       ["snapshot", "sessions/x", "--out", "f.vtp"], "bad frame from the server")
        expect_refused("stream with another frame's chunk inside a frame",
                       ["stream", "sessions/x", "--every-steps", "1", "--frames", "3",
                        "--out", "frames"], "bad frame from the server")
    finally:
        server.stop(0)
    if failures:
        print(f"hostile_server_test: {failures} failed")
        sys.exit(1)
    print("hostile_server_test: all passed")


if __name__ == "__main__":
    main()
