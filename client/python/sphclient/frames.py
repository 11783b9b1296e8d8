"""Frames of the sph.v1 frame format as numpy arrays.

The format is defined once, in proto/sph/v1/simulation_service.proto ("Frames"): a FrameHeader
and a payload of field blocks, sent as FrameChunks. This module reassembles the chunks, checks
the header as the proto asks a reader to, and decodes every dtype the server writes:

    "f32"  IEEE binary32          -> float32
    "f16"  IEEE binary16          -> float32 (exact)
    "u16"  quantised positions    -> float64, x = (1 - t) lo + t hi with t = q / 65535
    "u8"   FIELD_KIND             -> uint8
    "u32"  FIELD_ID               -> uint32

and a frame's surface (FrameRequestOptions.surface; FIELD_SURFACE_VERTEX, FIELD_SURFACE_FACE,
each with its own row count in FieldBlock.rows) as Frame.surface, a Surface of vertices
(num_vertices, dimension) and faces (num_faces, dimension) uint32 vertex indices: triangles in
3D, line segments in 2D.

It needs numpy and nothing else, not even the generated stubs (headers are read by attribute),
so validation/sphd_client.py loads this file by its path. Keep it free of package imports.
"""
from dataclasses import dataclass, field as dataclass_field

import numpy as np

# sph.v1.Field numbers and the names frames use for them (FIELD_POSITION -> "position").
FIELD_NAMES = {1: "position", 2: "velocity", 3: "density", 4: "pressure", 5: "kind", 6: "id"}
FIELD_NUMBERS = {name: number for number, name in FIELD_NAMES.items()}
# Units of the decoded arrays, for labels.
FIELD_UNITS = {"position": "m", "velocity": "m/s", "speed": "m/s", "density": "kg/m³",
               "pressure": "Pa", "kind": "", "id": ""}

_DTYPES = {"f32": np.dtype("<f4"), "f16": np.dtype("<f2"), "u16": np.dtype("<u2"),
           "u8": np.dtype("u1"), "u32": np.dtype("<u4")}
# The dtypes each known field may have (the proto's table); vectors have `dimension` components.
_FIELD_DTYPES = {1: ("f32", "f16", "u16"), 2: ("f32", "f16"), 3: ("f32", "f16"),
                 4: ("f32", "f16"), 5: ("u8",), 6: ("u32",)}
_VECTOR_FIELDS = (1, 2)
FIELD_SURFACE_VERTEX, FIELD_SURFACE_FACE = 7, 8
_SURFACE_FIELDS = {FIELD_SURFACE_VERTEX: ("surface vertex", ("f32", "f16", "u16")),
                   FIELD_SURFACE_FACE: ("surface face", ("u32",))}


class FrameError(ValueError):
    """A frame that contradicts its own header or a broken chunk sequence; says what is wrong."""


def validate_header(header):
    """Checks a FrameHeader's layout as the proto asks a reader to; raises FrameError naming
    the problem (as client/frame_decoder.cc's validate_frame_header does)."""
    dim, n, payload = header.dimension, header.num_particles, header.payload_bytes
    if dim not in (2, 3):
        raise FrameError(f"header.dimension: {dim} is not 2 or 3")
    if n < 0:
        raise FrameError(f"header.num_particles: {n} < 0")
    if payload < 0:
        raise FrameError(f"header.payload_bytes: {payload} < 0")
    if header.num_chunks < 1:
        raise FrameError(f"header.num_chunks: {header.num_chunks} < 1")
    seen, spans, total = set(), [], 0
    for i, b in enumerate(header.blocks):
        path = f"header.blocks[{i}]."
        if b.field == 0:
            raise FrameError(path + "field: FIELD_UNSPECIFIED")
        if b.field in seen:
            raise FrameError(f"{path}field: {b.field} given twice")
        seen.add(b.field)
        if b.dtype not in _DTYPES:
            raise FrameError(f"{path}dtype: unknown dtype {b.dtype!r}")
        components = b.components
        rows = n
        if b.field in _SURFACE_FIELDS:
            # Not per particle: dimension components per row, rows of the block's own.
            name, dtypes = _SURFACE_FIELDS[b.field]
            if b.dtype not in dtypes:
                raise FrameError(f'{path}dtype: "{b.dtype}" is not a dtype of {name}')
            if components != dim:
                raise FrameError(f"{path}components: {components} for {name}, expected {dim}")
            rows = b.rows
            if rows < 0:
                raise FrameError(f"{path}rows: {rows} < 0")
            if header.HasField("surface"):
                want = (header.surface.num_vertices if b.field == FIELD_SURFACE_VERTEX
                        else header.surface.num_faces)
                if rows != want:
                    unit = "vertices" if b.field == FIELD_SURFACE_VERTEX else "faces"
                    raise FrameError(f"{path}rows: {rows}, but header.surface says {want} {unit}")
        elif b.field in _FIELD_DTYPES:
            if b.dtype not in _FIELD_DTYPES[b.field]:
                raise FrameError(f'{path}dtype: "{b.dtype}" is not a dtype of '
                                 f"{FIELD_NAMES[b.field]}")
            expected = dim if b.field in _VECTOR_FIELDS else 1
            if components != expected:
                raise FrameError(f"{path}components: {components} for {FIELD_NAMES[b.field]}, "
                                 f"expected {expected}")
        elif components < 1:
            raise FrameError(f"{path}components: {components} < 1")
        if b.offset < 0 or b.length < 0 or b.offset + b.length > payload:
            raise FrameError(f"{path}offset {b.offset}, length {b.length}: outside the payload "
                             f"of {payload} bytes")
        size = _DTYPES[b.dtype].itemsize
        if rows * components * size != b.length:
            what = "rows" if b.field in _SURFACE_FIELDS else "particles"
            raise FrameError(f"{path}length: {b.length} bytes, but {rows} {what} x {components} "
                             f"components x {size} bytes ({b.dtype}) disagree")
        if b.dtype == "u16":
            if len(b.quantization_lo) != components or len(b.quantization_hi) != components:
                raise FrameError(f"{path}quantization_lo/hi: {len(b.quantization_lo)}/"
                                 f"{len(b.quantization_hi)} values, expected {components} for "
                                 "dtype u16")
            if not (np.all(np.isfinite(b.quantization_lo)) and
                    np.all(np.isfinite(b.quantization_hi))):
                raise FrameError(f"{path}quantization_lo/hi: not finite")
        total += b.length
        spans.append((b.offset, b.length))
    if total != payload:
        raise FrameError(f"header.payload_bytes: {payload}, but the blocks' lengths sum to {total}")
    has_surface = header.HasField("surface")
    if not has_surface == (FIELD_SURFACE_VERTEX in seen) == (FIELD_SURFACE_FACE in seen):
        raise FrameError("header.surface: set, but a FIELD_SURFACE_VERTEX or FIELD_SURFACE_FACE "
                         "block is missing" if has_surface else
                         "header.blocks: surface blocks without header.surface")
    spans.sort()
    for (o0, l0), (o1, _) in zip(spans, spans[1:]):
        if o1 < o0 + l0:
            raise FrameError(f"header.blocks: the block at offset {o1} overlaps the one at {o0}")


def decode_blocks(header, payload):
    """The payload's blocks as {Field number: array of shape (rows, components)}: rows are
    num_particles, or a surface block's FieldBlock.rows.

    Blocks of Field values this module does not know are decoded by their dtype too (u16 ones
    without a box stay integers). Raises FrameError for a header that contradicts itself or a
    payload of another size.
    """
    validate_header(header)
    payload = memoryview(payload)
    if len(payload) != header.payload_bytes:
        raise FrameError(f"payload: {len(payload)} bytes, header.payload_bytes "
                         f"{header.payload_bytes}")
    arrays = {}
    for b in header.blocks:
        raw = np.frombuffer(payload[b.offset:b.offset + b.length], dtype=_DTYPES[b.dtype])
        rows = b.rows if b.field in _SURFACE_FIELDS else header.num_particles
        raw = raw.reshape(rows, b.components)
        if b.dtype == "f16" or b.dtype == "f32":
            a = raw.astype(np.float32)  # native byte order; exact for f16
        elif b.dtype == "u16" and len(b.quantization_lo) == b.components:
            # (1 - t) lo + t hi: exactly lo and hi at the ends, finite for any finite box.
            t = raw.astype(np.float64) / 65535.0
            lo = np.asarray(b.quantization_lo, dtype=np.float64)
            hi = np.asarray(b.quantization_hi, dtype=np.float64)
            a = (1.0 - t) * lo + t * hi
        else:
            a = raw.astype(raw.dtype.newbyteorder("="))
        arrays[b.field] = a
    return arrays


@dataclass
class Probes:
    """Probe samples as arrays (sph.v1.ProbeSamples): sample i was taken after step steps[i] at
    time times[i] (s); values[i, k] is probe names[k]'s value. probes["name"] is one column."""
    names: list
    first_sample: int
    steps: np.ndarray   # int64, (samples,)
    times: np.ndarray   # float64, (samples,), s
    values: np.ndarray  # float64, (samples, len(names))
    samples_dropped: int = 0

    @classmethod
    def from_message(cls, samples):
        names = list(samples.names)
        values = np.asarray(samples.values, dtype=np.float64)
        rows = len(values) // len(names) if names else 0
        return cls(names=names, first_sample=int(samples.first_sample),
                   steps=np.asarray(samples.steps, dtype=np.int64),
                   times=np.asarray(samples.times, dtype=np.float64),
                   values=values.reshape(rows, len(names)),
                   samples_dropped=int(samples.samples_dropped))

    def __len__(self):
        return len(self.steps)

    def __getitem__(self, name):
        return self.values[:, self.names.index(name)]

    def extend(self, other):
        """This followed by `other` (the next page of GetProbes)."""
        if not self.names:
            return other
        return Probes(self.names, self.first_sample, np.concatenate([self.steps, other.steps]),
                      np.concatenate([self.times, other.times]),
                      np.concatenate([self.values, other.values]),
                      max(self.samples_dropped, other.samples_dropped))


@dataclass
class Surface:
    """A frame's water surface (docs/surfaces.md). 3D: `faces` are triangles of vertex indices,
    wound counter-clockwise seen from outside the fluid; 2D: line segments with the fluid on
    their left, in closed loops. `info` is the header's sph.v1.SurfaceInfo (num_vertices,
    num_faces, voxel_size and radius in m, wall_seconds)."""
    vertices: np.ndarray  # (num_vertices, dimension), m; float32, or float64 from "u16"
    faces: np.ndarray     # (num_faces, dimension) uint32
    info: object          # sph.v1.SurfaceInfo

    num_vertices = property(lambda self: len(self.vertices))
    num_faces = property(lambda self: len(self.faces))
    dimension = property(lambda self: self.vertices.shape[1])

    def volume(self):
        """The volume the closed mesh encloses (3D, m^3) or the area inside the closed
        polylines (2D, m^2), by the divergence theorem, in float64: sum over triangles of
        a . (b x c) / 6, over segments of (a x b) / 2 (holes count negative)."""
        v = self.vertices.astype(np.float64)
        if len(self.faces) == 0:
            return 0.0
        if self.dimension == 3:
            a, b, c = (v[self.faces[:, k]] for k in range(3))
            return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
        a, b = v[self.faces[:, 0]], v[self.faces[:, 1]]
        return float((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum() / 2.0)

    def area(self):
        """The mesh's area (3D, m^2) or the polylines' length (2D, m), in float64."""
        v = self.vertices.astype(np.float64)
        if len(self.faces) == 0:
            return 0.0
        if self.dimension == 3:
            a, b, c = (v[self.faces[:, k]] for k in range(3))
            return float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum() / 2.0)
        return float(np.linalg.norm(v[self.faces[:, 1]] - v[self.faces[:, 0]], axis=1).sum())

    def __repr__(self):
        kind = "triangles" if self.dimension == 3 else "segments"
        return (f"Surface({self.num_vertices} vertices, {self.num_faces} {kind}, "
                f"voxel {self.info.voxel_size:g} m)")


@dataclass
class Frame:
    """One decoded frame. `arrays` maps a field name ("position", "velocity", "density",
    "pressure", "kind", "id") to its array, rows in the proto's order (fluid particles by id,
    then solids); vectors are (num_particles, dimension), scalars (num_particles,). A field the
    frame does not carry is absent (its attribute is None). `surface` is the Surface when the
    request asked for one (FrameRequestOptions.surface), else None."""
    header: object  # sph.v1.FrameHeader
    arrays: dict = dataclass_field(default_factory=dict)
    surface: object = None  # Surface

    index = property(lambda self: self.header.frame_index)
    step = property(lambda self: self.header.step)
    time = property(lambda self: self.header.time)  # s
    num_particles = property(lambda self: self.header.num_particles)
    dimension = property(lambda self: self.header.dimension)
    diagnostics = property(lambda self: self.header.diagnostics)
    frames_missed = property(lambda self: self.header.frames_missed)
    position = property(lambda self: self.arrays.get("position"))  # m
    velocity = property(lambda self: self.arrays.get("velocity"))  # m/s
    density = property(lambda self: self.arrays.get("density"))    # kg/m^3
    pressure = property(lambda self: self.arrays.get("pressure"))  # Pa
    kind = property(lambda self: self.arrays.get("kind"))          # 0 fluid, 1 solid
    id = property(lambda self: self.arrays.get("id"))

    @property
    def probes(self):
        """The probe samples this frame brought (FrameHeader.probes) as Probes."""
        return Probes.from_message(self.header.probes)

    @property
    def encodings(self):
        """The wire dtype of each field: {"position": "u16", ...}."""
        return {FIELD_NAMES[b.field]: b.dtype for b in self.header.blocks
                if b.field in FIELD_NAMES}

    def plot(self, **kwargs):
        """plot.plot_frame(self, ...): a matplotlib Axes (see there)."""
        from . import plot
        return plot.plot_frame(self, **kwargs)

    def __repr__(self):
        fields = ", ".join(f"{k} {v.dtype}{list(v.shape)}" for k, v in self.arrays.items())
        return (f"Frame(step {self.step}, t = {self.time:g} s, {self.num_particles} particles, "
                f"{self.dimension}D: {fields})")


def decode_frame(header, payload):
    """A Frame from a complete header and payload (FrameError when they disagree, or when a
    surface face names a vertex past the last)."""
    arrays = {}
    blocks = decode_blocks(header, payload)
    for number, a in blocks.items():
        if number in FIELD_NAMES:
            arrays[FIELD_NAMES[number]] = a if number in _VECTOR_FIELDS else a[:, 0]
    surface = None
    if header.HasField("surface"):
        faces = blocks[FIELD_SURFACE_FACE]
        nv = header.surface.num_vertices
        if faces.size and int(faces.max()) >= nv:
            i = int(np.argmax(faces.max(axis=1) >= nv))
            raise FrameError(f"surface: face {i} has vertex index {int(faces[i].max())}, not "
                             f"below the {nv} vertices")
        surface = Surface(vertices=blocks[FIELD_SURFACE_VERTEX], faces=faces,
                          info=header.surface)
    return Frame(header=header, arrays=arrays, surface=surface)


class FrameAssembler:
    """Reassembles FrameChunks into Frames: add(chunk) returns None while a frame needs more
    chunks and the Frame on its last chunk. A missing, repeated or out-of-order chunk, another
    frame's chunk or more or less data than payload_bytes raises FrameError, and the partial
    frame is dropped."""

    def __init__(self):
        self._header = None
        self._next = 0
        self._parts = []
        self._size = 0

    def add(self, chunk):
        fi, ci = chunk.frame_index, chunk.chunk_index
        if self._header is None:
            if ci != 0:
                raise FrameError(f"chunk {ci} of frame {fi} without its chunk 0")
            if not chunk.HasField("header"):
                raise FrameError(f"chunk 0 of frame {fi} has no header")
            if chunk.header.frame_index != fi:
                raise FrameError(f"chunk 0 of frame {fi}: header.frame_index is "
                                 f"{chunk.header.frame_index}")
            try:
                validate_header(chunk.header)
            except FrameError as e:
                raise FrameError(f"frame {fi}: {e}") from None
            self._header = chunk.header
        elif fi != self._header.frame_index or ci != self._next or chunk.HasField("header"):
            expected = (self._header.frame_index, self._next)
            self._reset()
            raise FrameError(f"chunk {ci} of frame {fi}: expected chunk {expected[1]} of frame "
                             f"{expected[0]} (or a header where only chunk 0 may have one)")
        header = self._header
        self._size += len(chunk.data)
        if self._size > header.payload_bytes:
            self._reset()
            raise FrameError(f"chunk {ci} of frame {fi}: more data than payload_bytes "
                             f"{header.payload_bytes}")
        self._parts.append(chunk.data)
        self._next += 1
        if self._next < header.num_chunks:
            return None
        payload = b"".join(self._parts)
        self._reset()
        if len(payload) != header.payload_bytes:
            raise FrameError(f"frame {fi} ended after {len(payload)} of its "
                             f"{header.payload_bytes} payload bytes")
        return decode_frame(header, payload)

    def _reset(self):
        self._header, self._next, self._parts, self._size = None, 0, [], 0
