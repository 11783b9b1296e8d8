"""The client: a connection to sphd (Client) and handles to its sessions (Session).

Every method is one or a few sph.v1 RPCs (proto/sph/v1/simulation_service.proto); replies the
proto already documents well (Session, StepSessionResponse, GetServerInfoResponse) are returned
as those messages, frames and probes as numpy arrays (frames.py). Failures raise SphError.
"""
import json
import os
import re

import grpc
from google.protobuf import json_format

from sph.v1 import scene_pb2, simulation_service_pb2 as pb, simulation_service_pb2_grpc as rpc

from .errors import InvalidArgument, SphError, Unavailable, from_rpc_error
from .frames import FrameAssembler, FrameError, Probes

DEFAULT_FIELDS = ("position", "velocity", "density", "pressure")
# Pieces a checkpoint is uploaded in (RestoreSession): well inside gRPC's 4 MiB default.
_UPLOAD_PIECE_BYTES = 1 << 20


def connect(address="127.0.0.1:50051", root_cert=None, token=None, token_file=None,
            timeout=10.0, options=()):
    """A Client connected to sphd at HOST:PORT; waits up to `timeout` s for the connection.

    root_cert:  PEM bytes, or the path of a PEM file, of the CA that signed sphd's certificate
                (sphd --tls_cert_file); given, the channel uses TLS.
    token:      the bearer token (sphd --auth_token_file), or token_file, a file holding it.
    options:    extra grpc channel options, e.g. [("grpc.ssl_target_name_override", "sphd")].
    Raises Unavailable when no server answers in time.
    """
    client = Client(address, root_cert=root_cert, token=token, token_file=token_file,
                    options=options)
    try:
        grpc.channel_ready_future(client.channel).result(timeout=timeout)
    except grpc.FutureTimeoutError:
        client.close()
        tls = " over TLS (is root_cert the CA of its certificate?)" if root_cert else ""
        raise Unavailable(grpc.StatusCode.UNAVAILABLE,
                          f"no connection to {address}{tls} within {timeout:g} s",
                          hint="is sphd running? give its address as HOST:PORT") from None
    return client


def _read_bytes(data_or_path):
    if isinstance(data_or_path, (bytes, bytearray)):
        return bytes(data_or_path)
    with open(data_or_path, "rb") as f:
        return f.read()


def _enum_value(enum, prefix, value, what, field):
    """An enum number from a short name ("float16"), a full name, or a number."""
    if isinstance(value, int):
        return value
    name = str(value).upper()
    if not name.startswith(prefix):
        name = prefix + name
    try:
        return enum.Value(name)
    except ValueError:
        valid = ", ".join(n[len(prefix):].lower() for n in enum.keys()
                          if not n.endswith("UNSPECIFIED"))
        raise InvalidArgument(grpc.StatusCode.INVALID_ARGUMENT,
                              f"{field}: unknown {what} {value!r}; one of {valid}", field) from None


# surface= keys and the SurfaceRequest fields they set (docs/surfaces.md, "Parameters").
SURFACE_PARAMS = {"voxel": "voxel_factor", "radius": "radius_factor", "closing": "closing_factor",
                  "smoothing": "smoothing_iterations", "adaptivity": "adaptivity",
                  "omit_particles": "omit_particles"}


def surface_request(surface):
    """A SurfaceRequest from True (the defaults), a dict of SURFACE_PARAMS' keys or the
    proto's field names ({"voxel": 0.4, "smoothing": 0, "omit_particles": True}), or a
    SurfaceRequest; None or False: None. An unknown key is InvalidArgument naming it."""
    if surface is None or surface is False:
        return None
    if surface is True:
        return pb.SurfaceRequest()
    if isinstance(surface, pb.SurfaceRequest):
        return surface
    req = pb.SurfaceRequest()
    for key, value in dict(surface).items():
        name = SURFACE_PARAMS.get(key, key)
        if name not in SURFACE_PARAMS.values():
            valid = ", ".join(SURFACE_PARAMS)
            raise InvalidArgument(grpc.StatusCode.INVALID_ARGUMENT,
                                  f"frame.surface: unknown parameter {key!r}; one of {valid}",
                                  "frame.surface")
        setattr(req, name, value)
    return req


def frame_options(fields=DEFAULT_FIELDS, encoding="float32", particles="fluid", surface=None):
    """A FrameRequestOptions from names: fields of position, velocity, density, pressure, kind,
    id; encoding float32, float16 or quantized16; particles fluid or all; surface (see
    surface_request) asks for the fluid's surface with each frame (Frame.surface); with
    omit_particles the frame has the surface alone and `fields` are not sent."""
    if isinstance(fields, str):
        fields = [f.strip() for f in fields.split(",")]
    surface = surface_request(surface)
    if surface is not None and surface.omit_particles:
        fields = []  # the surface alone: no particle fields (sphd refuses any)
    return pb.FrameRequestOptions(
        surface=surface,
        fields=[_enum_value(pb.Field, "FIELD_", f, "field", f"frame.fields[{i}]")
                for i, f in enumerate(fields)],
        encoding=_enum_value(pb.Encoding, "ENCODING_", encoding, "encoding", "frame.encoding"),
        particles=_enum_value(pb.ParticleSet, "PARTICLE_SET_", particles, "particle set",
                              "frame.particles"))


def _json_error(error, where):
    """InvalidArgument for a json_format.ParseError, its message starting with the field path
    (as sphd's do) where the error names one: "fluid.viscosity.artificial.alhpa: ..."."""
    text = str(error)
    chain = re.findall(r"Failed to parse (\w+) field: ", text)
    rest = re.sub(r"Failed to parse \w+ field: ", "", text)
    first = rest.split("\n")[0]
    at = re.search(r'at "?Scene\.?([\w.\[\]]*?)"?\.?$', first)
    path = at.group(1) if at else ".".join(chain)
    named = re.search(r'has no field named "(\w+)"', first)
    if named:
        path = f"{path}.{named.group(1)}" if path else named.group(1)
    enum = re.search(r"for enum type ([\w.]+)", first)
    if enum:
        values = scene_pb2.DESCRIPTOR.pool.FindEnumTypeByName(enum.group(1)).values
        rest += " Valid: " + ", ".join(v.name for v in values if v.number != 0) + "."
    message = f"{path}: {rest} (in {where})" if path else f"{where}: {rest}"
    return InvalidArgument(grpc.StatusCode.INVALID_ARGUMENT, message, path or None)


def load_scene(scene):
    """An sph.v1.Scene from a Scene, a dict (the JSON mapping, as in scenes/*.json), JSON text
    or the path of a JSON file. A dict or file that is no Scene is InvalidArgument."""
    if isinstance(scene, scene_pb2.Scene):
        return scene
    if isinstance(scene, (str, os.PathLike)) and not str(scene).lstrip().startswith("{"):
        with open(scene, encoding="utf-8") as f:
            text = f.read()
        where = str(scene)
    else:
        text, where = scene, "scene"
    try:
        if isinstance(text, dict):
            return json_format.ParseDict(text, scene_pb2.Scene())
        return json_format.Parse(text, scene_pb2.Scene())
    except json_format.ParseError as e:
        raise _json_error(e, where) from None


class Client:
    """A channel to sphd, with the token added to every call. Use connect() to make one that
    has checked the server answers; close() (or `with`) when done."""

    def __init__(self, address, root_cert=None, token=None, token_file=None, options=()):
        self.address = address
        options = [("grpc.max_receive_message_length", 8 << 20), *options]
        if root_cert is not None:
            creds = grpc.ssl_channel_credentials(root_certificates=_read_bytes(root_cert))
            self.channel = grpc.secure_channel(address, creds, options=options)
        else:
            self.channel = grpc.insecure_channel(address, options=options)
        if token_file is not None:
            with open(token_file, encoding="utf-8") as f:
                token = f.read().strip()
        self._metadata = (("authorization", f"Bearer {token}"),) if token else ()
        self.stub = rpc.SimulationServiceStub(self.channel)
        self._health = self.channel.unary_unary("/grpc.health.v1.Health/Check",
                                                request_serializer=lambda b: b,
                                                response_deserializer=lambda b: b)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self.channel.close()

    def call(self, method, request, timeout=None):
        """One unary RPC by name ("GetSession"), its failure as SphError."""
        try:
            return getattr(self.stub, method)(request, timeout=timeout, metadata=self._metadata)
        except grpc.RpcError as e:
            raise from_rpc_error(e, self.address) from None

    def health(self, timeout=10.0):
        """The standard health service's status: "SERVING", "NOT_SERVING" or "UNKNOWN"."""
        try:
            reply = self._health(b"", timeout=timeout)
        except grpc.RpcError as e:
            raise from_rpc_error(e, self.address) from None
        # HealthCheckResponse: field 1 (status) as a varint; absent = 0.
        status = reply[1] if len(reply) >= 2 and reply[0] == 0x08 else 0
        return {1: "SERVING", 2: "NOT_SERVING"}.get(status, "UNKNOWN")

    def server_info(self, timeout=30.0):
        """GetServerInfoResponse: version, encodings, fields, limits, scene choices."""
        return self.call("GetServerInfo", pb.GetServerInfoRequest(), timeout)

    def list_sessions(self, timeout=30.0):
        """The open sessions (sph.v1.Session, without their scenes)."""
        return list(self.call("ListSessions", pb.ListSessionsRequest(), timeout).sessions)

    def session(self, name):
        """A handle to an existing session, by name ("sessions/ID") or bare id."""
        return Session(self, name if name.startswith("sessions/") else f"sessions/{name}")

    def create_session(self, scene=None, checkpoint=None, session_id="", timeout=60.0):
        """Creates a session from a scene (Scene, dict, JSON text or file path) at t = 0, or
        from a checkpoint (bytes or a file path; at most the server's receive limit, else use
        restore()). Returns its Session handle; `with` deletes it at the end of the block."""
        if (scene is None) == (checkpoint is None):
            raise ValueError("create_session: give exactly one of scene, checkpoint")
        if scene is not None:
            req = pb.CreateSessionRequest(scene=load_scene(scene), session_id=session_id)
        else:
            req = pb.CreateSessionRequest(checkpoint=_read_bytes(checkpoint),
                                          session_id=session_id)
        return Session(self, self.call("CreateSession", req, timeout).session.name)

    def restore(self, checkpoint, session_id="", timeout=300.0):
        """A new session from a checkpoint of any size (bytes or a file path), uploaded in
        pieces (RestoreSession). Returns its Session handle."""
        data = _read_bytes(checkpoint)

        def pieces():
            for i in range(0, max(1, len(data)), _UPLOAD_PIECE_BYTES):
                yield pb.RestoreSessionRequest(session_id=session_id if i == 0 else "",
                                               data=data[i:i + _UPLOAD_PIECE_BYTES])
        try:
            reply = self.stub.RestoreSession(pieces(), timeout=timeout, metadata=self._metadata)
        except grpc.RpcError as e:
            raise from_rpc_error(e, self.address) from None
        return Session(self, reply.session.name)


class Session:
    """A handle to one session on the server: its name and the client. Holds no state of its
    own, so any number of handles may name one session."""

    def __init__(self, client, name):
        self.client = client
        self.name = name

    def __repr__(self):
        return f"Session({self.name!r})"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        try:
            self.delete()
        except SphError:
            pass  # already gone (expired, deleted, or the server stopped)

    def info(self, timeout=30.0):
        """The session (sph.v1.Session): state, scene, compiled facts, last diagnostics."""
        return self.client.call("GetSession", pb.GetSessionRequest(name=self.name),
                                timeout).session

    def step(self, steps=None, until_time=None, timeout=None):
        """Advances by `steps` steps or to simulated time `until_time` (s); exactly one.
        Returns the StepSessionResponse (steps_taken, diagnostics, state, diagnosis, probes)."""
        if (steps is None) == (until_time is None):
            raise ValueError("step: give exactly one of steps, until_time")
        req = (pb.StepSessionRequest(name=self.name, steps=steps) if steps is not None else
               pb.StepSessionRequest(name=self.name, until_time=until_time))
        return self.client.call("StepSession", req, timeout)

    def reset(self, timeout=30.0):
        """Back to t = 0 (clears a divergence); the Session message."""
        return self.client.call("ResetSession", pb.ResetSessionRequest(name=self.name),
                                timeout).session

    def delete(self, timeout=30.0):
        self.client.call("DeleteSession", pb.DeleteSessionRequest(name=self.name), timeout)

    def frame(self, fields=DEFAULT_FIELDS, encoding="float32", particles="fluid", surface=None,
              timeout=60.0):
        """The current state as a Frame (GetFrame); surface=True (or parameters) adds the
        fluid's surface, Frame.surface."""
        req = pb.GetFrameRequest(name=self.name,
                                 frame=frame_options(fields, encoding, particles, surface))
        frames = list(FrameStream(self.client, self.client.stub.GetFrame, req, timeout))
        if len(frames) != 1:
            raise FrameError(f"GetFrame sent {len(frames)} frames, not 1")
        return frames[0]

    def stream(self, every_steps=0, every_time=0.0, until_time=0.0, max_frames=0,
               fields=DEFAULT_FIELDS, encoding="float32", particles="fluid", surface=None,
               latest_only=False, watch=False, timeout=None):
        """Advances the session and yields a Frame every `every_steps` steps or `every_time` s
        (one of them), until simulated time `until_time` or after `max_frames` frames; the first
        frame is the state at the start. latest_only: the run does not wait for this client
        (Frame.frames_missed counts what it skipped). watch: only watch frames another stream
        produces. surface=True (or parameters, see surface_request): each frame's Frame.surface.
        Returns a FrameStream: iterate it; `.diagnosis` is set if the session diverged.
        """
        req = pb.StreamFramesRequest(
            name=self.name, frame=frame_options(fields, encoding, particles, surface),
            every_steps=every_steps, every_time=every_time, until_time=until_time,
            max_frames=max_frames, watch=watch,
            delivery=pb.DELIVERY_LATEST_ONLY if latest_only else pb.DELIVERY_LOSSLESS)
        return FrameStream(self.client, self.client.stub.StreamFrames, req, timeout)

    def probes(self, since_sample=0, timeout=60.0):
        """Every probe sample kept from `since_sample` on, as Probes (GetProbes, all pages)."""
        out = None
        while True:
            req = pb.GetProbesRequest(name=self.name, since_sample=since_sample)
            reply = self.client.call("GetProbes", req, timeout)
            page = Probes.from_message(reply.samples)
            out = page if out is None else out.extend(page)
            if len(page) == 0 or reply.next_sample <= since_sample:
                return out
            since_sample = reply.next_sample

    def checkpoint(self, path=None, timeout=300.0):
        """The session's checkpoint file as bytes (CheckpointSession); also written to `path`
        if given."""
        parts, size = [], 0
        try:
            for msg in self.client.stub.CheckpointSession(
                    pb.CheckpointSessionRequest(name=self.name), timeout=timeout,
                    metadata=self.client._metadata):
                if msg.offset != size:
                    raise FrameError(f"checkpoint piece at offset {msg.offset}, expected {size}")
                parts.append(msg.data)
                size += len(msg.data)
                total = msg.total_bytes
        except grpc.RpcError as e:
            raise from_rpc_error(e, self.client.address) from None
        data = b"".join(parts)
        if parts and size != total:
            raise FrameError(f"checkpoint ended after {size} of its {total} bytes")
        if path is not None:
            with open(path, "wb") as f:
                f.write(data)
        return data

    def save(self, timeout=300.0):
        """Writes the session to the server's state directory now (SaveSession; sphd
        --state_dir) and returns once it is on disk: the sph.v1.SaveSessionResponse (written,
        path, step, time, bytes, write_seconds). FailedPrecondition when the server keeps no
        state directory; the write's error (e.g. ResourceExhausted for a full disk)."""
        return self.client.call("SaveSession", pb.SaveSessionRequest(name=self.name), timeout)

    def fork(self, session_id="", timeout=300.0):
        """A new session with a copy of this one's complete state (ForkSession): its handle."""
        req = pb.ForkSessionRequest(name=self.name, session_id=session_id)
        return Session(self.client, self.client.call("ForkSession", req, timeout).session.name)


class FrameStream:
    """The frames of a StreamFrames or GetFrame call, decoded as they complete. Iterate it;
    cancel() (or leaving a `with` block) ends the call. After the end, `diagnosis` holds the
    sph.v1.Diagnosis if the stream ended because the session diverged, else None."""

    def __init__(self, client, method, request, timeout):
        self._client = client
        self._assembler = FrameAssembler()
        self._cancelled = False
        self.diagnosis = None
        try:
            self._call = method(request, timeout=timeout, metadata=client._metadata)
        except grpc.RpcError as e:
            raise from_rpc_error(e, client.address) from None

    def __iter__(self):
        return self

    def __next__(self):
        while True:
            try:
                msg = next(self._call)
            except grpc.RpcError as e:
                if self._cancelled and e.code() == grpc.StatusCode.CANCELLED:
                    raise StopIteration from None
                raise from_rpc_error(e, self._client.address) from None
            if getattr(msg, "diagnosis", None) is not None and msg.HasField("diagnosis"):
                self.diagnosis = msg.diagnosis
            if msg.HasField("chunk"):
                frame = self._assembler.add(msg.chunk)
                if frame is not None:
                    return frame

    def cancel(self):
        self._cancelled = True
        self._call.cancel()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.cancel()


def scene_to_dict(scene):
    """A Scene as the dict of its JSON mapping (the inverse of load_scene for a dict)."""
    return json.loads(json_format.MessageToJson(scene))
