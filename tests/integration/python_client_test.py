#!/usr/bin/python3
"""A Python client generated from the protos (Debian's python3-grpcio) runs a scene end to end
against the real sphd: health check, the server's scene choices, create, scenes the server
refuses (each error names its field's path), step, stream and decode frames, malformed messages
on every method, delete.

usage: python_client_test.py SPHD_BINARY PROTO_DIR
"""
import os
import signal
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np


def main():
    sphd, proto_dir = sys.argv[1], sys.argv[2]
    work = tempfile.mkdtemp(prefix="sphd-py-")
    # Generate the stubs with protoc and gRPC's Python plugin.
    subprocess.run(["protoc", f"-I{proto_dir}", f"--python_out={work}", f"--grpc_out={work}",
                    "--plugin=protoc-gen-grpc=/usr/bin/grpc_python_plugin",
                    f"{proto_dir}/sph/v1/scene.proto",
                    f"{proto_dir}/sph/v1/simulation_service.proto"], check=True)
    for d in ("sph", "sph/v1"):
        open(os.path.join(work, d, "__init__.py"), "a").close()
    sys.path.insert(0, work)
    import grpc
    from sph.v1 import scene_pb2 as sc
    from sph.v1 import simulation_service_pb2 as pb
    from sph.v1 import simulation_service_pb2_grpc as rpc

    port_file = os.path.join(work, "port")
    log = open(os.path.join(work, "sphd.log"), "w")
    proc = subprocess.Popen([sphd, "--listen", "127.0.0.1:0", "--port_file", port_file],
                            stdout=log, stderr=log)
    try:
        for _ in range(500):
            if os.path.exists(port_file) and open(port_file).read().strip():
                break
            time.sleep(0.02)
        port = open(port_file).read().strip()
        channel = grpc.insecure_channel(f"127.0.0.1:{port}")
        grpc.channel_ready_future(channel).result(timeout=10)

        # The standard health service answers SERVING (field 1 = 1), with no token.
        check = channel.unary_unary("/grpc.health.v1.Health/Check",
                                    request_serializer=lambda b: b,
                                    response_deserializer=lambda b: b)
        assert check(b"") == b"\x08\x01", "health check is not SERVING"

        # Server reflection lists the service, so generic tools need no .proto files.
        reflect = channel.stream_stream(
            "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
            request_serializer=lambda b: b, response_deserializer=lambda b: b)
        listing = next(reflect(iter([b"\x3a\x00"])))  # list_services: ""
        assert b"sph.v1.SimulationService" in listing, listing

        stub = rpc.SimulationServiceStub(channel)

        # GetServerInfo lists every choice of the scene (a message holding one oneof, or an
        # enum) with its options, as a scene names them.
        info = stub.GetServerInfo(pb.GetServerInfoRequest())
        choices = {c.field: list(c.options) for c in info.scene_choices}
        assert len(choices) == len(info.scene_choices), "a choice listed twice"
        # The lecture's methods are among them (the full lists are the descriptors', below).
        some = {
            "kernel": "KERNEL_CUBIC_SPLINE",
            "fluid.equation_of_state": "tait",
            "fluid.viscosity": "laminar",
            "fluid.density": "summation",
            "time_step": "adaptive",
            "walls": "solid_particles",
            "boundary.model": "SOLID_MODEL_REST_DENSITY",
            "boundary.pressure": "SOLID_PRESSURE_MIRROR",
            "fluid_blocks[].shape": "box",
            "probes[].kind": "pressure",
            "bodies[].shape": "box",
            "bodies[].motion": "kinematic",
        }
        assert set(choices) == set(some) and all(v in choices[k] for k, v in some.items()), choices
        # The same list from the Python descriptors: each choice's options are the fields of
        # the oneof `kind` of its message type (or the enum's values but UNSPECIFIED). A proto3
        # `optional` field has a synthetic oneof of its own ("_name"), which is no choice: a
        # message of one optional scalar (monitor, fluid.shifting) is not one.
        def walk(d, path, out):
            for f in d.fields:
                p = f"{path}.{f.name}" if path else f.name
                if f.enum_type is not None:
                    out[p] = [v.name for v in f.enum_type.values if v.number != 0]
                elif f.message_type is not None:
                    m = f.message_type
                    real = [o for o in m.oneofs if not o.name.startswith("_")]
                    if len(real) == 1 and len(real[0].fields) == len(m.fields) > 0:
                        out[p] = [x.name for x in m.fields]
                    else:
                        walk(m, p + "[]" if f.label == f.LABEL_REPEATED else p, out)
            return out
        assert walk(sc.Scene.DESCRIPTOR, "", {}) == choices, walk(sc.Scene.DESCRIPTOR, "", {})

        def box(hi_x, hi_y):
            return sc.Box(lo=sc.Vec3(), hi=sc.Vec3(x=hi_x, y=hi_y))

        scene = sc.Scene(
            dimension=2,
            domain=box(5, 3),
            particle_spacing=0.05,
            fluid=sc.Fluid(equation_of_state=sc.EquationOfState(tait=sc.TaitEos(sound_speed=62.6)),
                           viscosity=sc.Viscosity(artificial=sc.ArtificialViscosity(alpha=0.02))),
            fluid_blocks=[sc.FluidBlock(shape=sc.Shape(box=box(1, 2)))])

        # Scenes the server refuses: INVALID_ARGUMENT naming the field's path in the new layout.
        # A scalar that is set is the client's value, 0 included; one not set is the default.
        def refused(change, message):
            bad = sc.Scene()
            bad.CopyFrom(scene)
            change(bad)
            try:
                stub.CreateSession(pb.CreateSessionRequest(scene=bad))
                raise AssertionError(f"accepted a scene that should fail with {message}")
            except grpc.RpcError as e:
                assert e.code() == grpc.StatusCode.INVALID_ARGUMENT, (e.code(), e.details())
                assert e.details().startswith(message), (e.details(), message)
        refused(lambda s: setattr(s.fluid.equation_of_state.tait, "sound_speed", -5),
                "fluid.equation_of_state.tait.sound_speed: must be >= 0 and finite, got -5")
        refused(lambda s: setattr(s.fluid.equation_of_state.tait, "gamma", 0),
                "fluid.equation_of_state.tait.gamma: must be in [1, 10], got 0")
        refused(lambda s: s.time_step.fixed.SetInParent(), "time_step.fixed.dt: required")
        refused(lambda s: s.time_step.SetInParent(), "time_step: name one of adaptive, fixed")
        refused(lambda s: setattr(s.time_step.fixed, "dt", 0),
                "time_step.fixed.dt: must be > 0 and finite, got 0")
        refused(lambda s: setattr(s.walls.reflect, "damping", 1.5),
                "walls.reflect.damping: must be in [0, 1], got 1.5")
        refused(lambda s: s.probes.add(name="p"),
                "probes[0].kind: required: one of pressure, water_height, front, kinetic_energy, "
                "max_density_error, mean_density_error")
        refused(lambda s: s.probes.add(name="f").kind.front.direction.SetInParent(),
                "probes[0].kind.front.direction: must be non-zero")
        refused(lambda s: setattr(s, "dimension", 4), "dimension: must be in [2, 3], got 4")
        refused(lambda s: setattr(s.fluid_blocks[0].shape.box.hi, "x", 6),
                "fluid_blocks[0].shape.box: must lie inside the domain")

        session = stub.CreateSession(pb.CreateSessionRequest(scene=scene)).session
        assert session.name.startswith("sessions/"), session.name
        assert session.facts.num_fluid == 800, session.facts.num_fluid
        # Not set: the defaults (gamma 7, and B = rho0 c0^2 / gamma from the sound speed).
        assert not session.scene.fluid.equation_of_state.tait.HasField("gamma")
        assert session.scene.fluid.equation_of_state.tait.sound_speed == 62.6

        r = stub.StepSession(pb.StepSessionRequest(name=session.name, until_time=0.1))
        assert abs(r.diagnostics.time - 0.1) < 1e-12 and r.steps_taken > 0

        # Stream 5 frames of positions (quantised) and velocities (float16) and decode them.
        req = pb.StreamFramesRequest(
            name=session.name, every_time=0.05, until_time=0.3,
            frame=pb.FrameRequestOptions(fields=[pb.FIELD_POSITION, pb.FIELD_VELOCITY],
                                         encoding=pb.ENCODING_QUANTIZED16))
        frames, payload, header = [], b"", None
        for msg in stub.StreamFrames(req):
            if not msg.HasField("chunk"):
                continue
            if msg.chunk.chunk_index == 0:
                header, payload = msg.chunk.header, b""
            payload += msg.chunk.data
            if msg.chunk.chunk_index == header.num_chunks - 1:
                assert len(payload) == header.payload_bytes
                arrays = {}
                for b in header.blocks:
                    raw = payload[b.offset:b.offset + b.length]
                    dt = {"f32": "<f4", "f16": "<f2", "u16": "<u2"}[b.dtype]
                    a = np.frombuffer(raw, dtype=dt).astype(np.float64).reshape(-1, b.components)
                    if b.dtype == "u16":
                        lo, hi = np.array(b.quantization_lo), np.array(b.quantization_hi)
                        a = lo + a / 65535.0 * (hi - lo)
                    arrays[b.field] = a
                frames.append((header.time, arrays))
        assert [round(t, 9) for t, _ in frames] == [0.1, 0.15, 0.2, 0.25, 0.3], [t for t, _ in frames]
        pos = frames[-1][1][pb.FIELD_POSITION]
        vel = frames[-1][1][pb.FIELD_VELOCITY]
        assert pos.shape == (800, 2) and vel.shape == (800, 2)
        assert np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
        assert pos[:, 0].min() >= -0.03 and pos[:, 0].max() > 1.2, "the column collapsed forwards"
        assert np.abs(vel).max() > 0.5

        # An invalid request names its field.
        try:
            stub.StepSession(pb.StepSessionRequest(name=session.name, steps=-1))
            raise AssertionError("negative steps accepted")
        except grpc.RpcError as e:
            assert e.code() == grpc.StatusCode.INVALID_ARGUMENT and "steps" in e.details()

        # Bytes that are no protobuf message, sent to every method of the service: each call is
        # refused, and the server and its session carry on.
        from google.protobuf import descriptor_pb2
        fdp = descriptor_pb2.FileDescriptorProto.FromString(pb.DESCRIPTOR.serialized_pb)
        methods = [m for svc in fdp.service if svc.name == "SimulationService" for m in svc.method]
        assert len(methods) == 14, [m.name for m in methods]
        raw = dict(request_serializer=lambda b: b, response_deserializer=lambda b: b)
        refused = {}
        for m in methods:
            path = f"/sph.v1.SimulationService/{m.name}"
            for junk in (b"\xff" * 16, b"\x0a\xff\x01", b"\x08" + b"\xff" * 11):
                try:
                    if m.client_streaming:
                        channel.stream_unary(path, **raw)(iter([junk, junk]), timeout=10)
                    elif m.server_streaming:
                        list(channel.unary_stream(path, **raw)(junk, timeout=10))
                    else:
                        channel.unary_unary(path, **raw)(junk, timeout=10)
                    raise AssertionError(f"{m.name} accepted {junk!r}")
                except grpc.RpcError as e:
                    assert e.code() in (grpc.StatusCode.INTERNAL, grpc.StatusCode.INVALID_ARGUMENT), \
                        (m.name, junk, e.code(), e.details())
                    refused[e.code().name] = refused.get(e.code().name, 0) + 1
        print(f"malformed messages: {sum(refused.values())} calls refused {refused}")
        listed = stub.ListSessions(pb.ListSessionsRequest()).sessions
        assert [x.name for x in listed] == [session.name], listed
        r2 = stub.StepSession(pb.StepSessionRequest(name=session.name, steps=3))
        assert r2.steps_taken == 3

        stub.DeleteSession(pb.DeleteSessionRequest(name=session.name))
        assert len(stub.ListSessions(pb.ListSessionsRequest()).sessions) == 0
    finally:
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=15)
    assert rc == 0, f"sphd exited {rc}"
    print("python client: 1 passed, 0 failed")


if __name__ == "__main__":
    main()
