#!/usr/bin/python3
"""Server reflection against the real sphd: a client with no .proto files learns every service
from reflection alone, in both versions (grpc.reflection.v1 and v1alpha), and calls the health
check, ListSessions and CreateSession with it.

usage: reflection_test.py python SPHD SCENES_DIR
       reflection_test.py buf SPHD SCENES_DIR BUF   (buf curl; exits 77, skipped, without BUF)

`python` builds message classes from the FileDescriptorProtos that reflection returns (Debian's
python3-grpcio and python3-protobuf); `buf` is `buf curl` from npm's @bufbuild/buf, a generic
client that knows nothing of sphd.
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

MODE, SPHD, SCENES = sys.argv[1:4]
BUF = sys.argv[4] if len(sys.argv) > 4 else ""
SERVICES = ["grpc.health.v1.Health", "grpc.reflection.v1.ServerReflection",
            "grpc.reflection.v1alpha.ServerReflection", "sph.v1.SimulationService"]
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what, file=sys.stderr)


def start_sphd(work):
    port_file = os.path.join(work, "port")
    log = open(os.path.join(work, "sphd.log"), "w")
    proc = subprocess.Popen([SPHD, "--listen", "127.0.0.1:0", "--port_file", port_file],
                            stdout=log, stderr=log)
    for _ in range(1000):
        if os.path.exists(port_file) and open(port_file).read().strip():
            break
        time.sleep(0.01)
    return proc, "127.0.0.1:" + open(port_file).read().strip()


# ---- protobuf's wire format, just enough to read the first reflection answer ----
def varint(b, i):
    v, shift = 0, 0
    while True:
        c = b[i]
        i += 1
        v |= (c & 0x7F) << shift
        shift += 7
        if c < 0x80:
            return v, i


def fields(b):
    """(number, bytes) of each length-delimited field of a message (others skipped)."""
    i, out = 0, []
    while i < len(b):
        key, i = varint(b, i)
        kind = key & 7
        if kind == 2:
            n, i = varint(b, i)
            out.append((key >> 3, b[i:i + n]))
            i += n
        elif kind == 0:
            _, i = varint(b, i)
        elif kind == 1:
            i += 8
        elif kind == 5:
            i += 4
        else:
            raise ValueError(f"wire type {kind}")
    return out


def string_field(number, text):
    data = text.encode()
    return bytes([number << 3 | 2, len(data)]) + data  # (names here are < 128 bytes)


def python_client(address, scene_path, version):
    import grpc
    from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory
    channel = grpc.insecure_channel(address)
    grpc.channel_ready_future(channel).result(timeout=10)
    method = f"/grpc.reflection.{version}.ServerReflection/ServerReflectionInfo"
    raw = channel.stream_stream(method, request_serializer=lambda b: b,
                                response_deserializer=lambda b: b)
    # Bootstrap: the reflection API's own descriptor, asked for in hand-encoded bytes
    # (file_containing_symbol = 4), read from field 4 (file_descriptor_response) -> 1.
    answer = next(raw(iter([string_field(4, f"grpc.reflection.{version}.ServerReflection")])))
    pool = descriptor_pool.DescriptorPool()
    added = set()

    def add_files(protos):
        todo = {p.name: p for p in protos if p.name not in added}
        while todo:  # dependencies first
            ready = [p for p in todo.values() if all(d in added for d in p.dependency)]
            check(ready, f"files whose imports never came: {list(todo)}")
            if not ready:
                return
            for p in ready:
                pool.Add(p)
                added.add(p.name)
                del todo[p.name]

    protos = [descriptor_pb2.FileDescriptorProto.FromString(fd)
              for n, sub in fields(answer) if n == 4 for m, fd in fields(sub) if m == 1]
    add_files(protos)
    factory = message_factory.MessageFactory(pool)
    cls = lambda name: factory.GetPrototype(pool.FindMessageTypeByName(name))
    Req = cls(f"grpc.reflection.{version}.ServerReflectionRequest")
    Resp = cls(f"grpc.reflection.{version}.ServerReflectionResponse")
    reflect = channel.stream_stream(method, request_serializer=Req.SerializeToString,
                                    response_deserializer=Resp.FromString)

    listing = next(reflect(iter([Req(list_services="")])))
    names = [s.name for s in listing.list_services_response.service]
    check(names == SERVICES, f"{version} list_services: {names}")
    # Every listed service's file, with its imports, through the same stream.
    requests = [Req(file_containing_symbol=n) for n in names]
    for name, reply in zip(names, reflect(iter(requests))):
        check(reply.WhichOneof("message_response") == "file_descriptor_response",
              f"{version} {name}: {reply}")
        add_files([descriptor_pb2.FileDescriptorProto.FromString(b)
                   for b in reply.file_descriptor_response.file_descriptor_proto])
    bad = next(reflect(iter([Req(file_containing_symbol="sph.v1.NoSuchThing")])))
    check(bad.error_response.error_code == 5, f"{version} unknown symbol: NOT_FOUND, got {bad}")

    def call(service, rpc, request):
        m = pool.FindServiceByName(service).FindMethodByName(rpc)
        ReqT, RespT = cls(m.input_type.full_name), cls(m.output_type.full_name)
        stub = channel.unary_unary(f"/{service}/{rpc}", request_serializer=ReqT.SerializeToString,
                                   response_deserializer=RespT.FromString)
        return stub(json_format.ParseDict(request, ReqT(), descriptor_pool=pool), timeout=30)

    health = call("grpc.health.v1.Health", "Check", {})
    check(health.status == 1, f"{version} health: {health}")  # SERVING
    scene = json.load(open(scene_path))
    created = call("sph.v1.SimulationService", "CreateSession", {"scene": scene})
    check(created.session.name.startswith("sessions/") and
          created.session.facts.num_fluid == 5000, f"{version} CreateSession: {created.session.name}")
    listed = call("sph.v1.SimulationService", "ListSessions", {})
    check(created.session.name in [s.name for s in listed.sessions], f"{version} ListSessions")
    call("sph.v1.SimulationService", "DeleteSession", {"name": created.session.name})
    channel.close()


def buf_client(address, scene_path, protocol):
    def curl(path, body=None):
        cmd = [BUF, "curl", "--protocol", "grpc", "--http2-prior-knowledge", "--reflect-protocol",
               protocol, f"http://{address}/{path}"]
        if body is not None:
            cmd += ["-d", json.dumps(body)]
        r = subprocess.run(cmd, capture_output=True, timeout=60)
        check(r.returncode == 0, f"buf curl {protocol} {path}: {r.returncode} {r.stderr[-500:]}")
        return json.loads(r.stdout or b"{}")

    r = subprocess.run([BUF, "curl", "--protocol", "grpc", "--http2-prior-knowledge",
                        "--reflect-protocol", protocol, "--list-services", f"http://{address}"],
                       capture_output=True, timeout=60)
    check(r.stdout.decode().split() == SERVICES, f"buf curl {protocol} --list-services: {r.stdout}")
    check(curl("grpc.health.v1.Health/Check").get("status") == "SERVING", f"{protocol} health")
    created = curl("sph.v1.SimulationService/CreateSession", {"scene": json.load(open(scene_path))})
    name = created.get("session", {}).get("name", "")
    check(name.startswith("sessions/"), f"buf curl {protocol} CreateSession: {str(created)[:300]}")
    listed = curl("sph.v1.SimulationService/ListSessions")
    check(name in [s["name"] for s in listed.get("sessions", [])], f"buf curl {protocol} ListSessions")
    curl("sph.v1.SimulationService/DeleteSession", {"name": name})


def main():
    if MODE == "buf" and not (BUF and os.access(BUF, os.X_OK)):
        print("buf not found (bash deploy/install_buf.sh, then cmake again with "
              "build/tools/node_modules/.bin on the PATH, or -DSPH_BUF_PROGRAM=...): skipped")
        sys.exit(77)
    work = tempfile.mkdtemp(prefix="reflection-test-")
    proc, address = start_sphd(work)
    scene = os.path.join(SCENES, "dam_break_2d.json")
    try:
        for version in ("v1", "v1alpha"):
            if MODE == "buf":
                buf_client(address, scene, "grpc-" + version)
            else:
                python_client(address, scene, version)
    finally:
        proc.send_signal(signal.SIGTERM)
        check(proc.wait(timeout=15) == 0, "sphd exits 0")
    print(f"reflection ({MODE}): {len(failures)} failed")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
