"""The measurement layer: the time series a case needs, from server probes or from frames.

A case names what it measures as a list of `Probe`s (the kinds are sph.v1.ProbeKind's oneof
fields). Two sources give the same series for them:

* `ProbeSource` puts them in the scene (Scene.probes) and reads the server's samples with
  GetProbes: no particle leaves the server.
* `FrameSource` leaves the scene alone and, after every stepping chunk, downloads the fluid
  particles (GetFrame) and evaluates each probe's definition (scene.proto) with numpy. The
  kinetic-energy and density-error probes come from the step reply's Diagnostics, which carry
  the same numbers, so they need no frame.

`make_source()` picks one; `--measure` on the command line (default `auto`: probes when the
server answers GetProbes, frames otherwise) is the one switch.
"""
from dataclasses import dataclass, field

import numpy as np

PRESSURE, WATER_HEIGHT, FRONT, KINETIC_ENERGY, MAX_DENSITY_ERROR, MEAN_DENSITY_ERROR = (
    "pressure", "water_height", "front", "kinetic_energy", "max_density_error", "mean_density_error")
# A transducer on a wall or obstacle face (server probes only: its definition, the pressure
# extrapolated to the face and averaged over a disc, is the server's, server/engine/probes.h).
WALL_PRESSURE = "wall_pressure"


class NonFiniteFrame(RuntimeError):
    """A downloaded frame held NaN or Inf."""


@dataclass
class Probe:
    """One measured quantity; mirrors sph.v1.Probe (units as there: Pa, m, J/m in 2D)."""
    name: str
    kind: str
    point: tuple = (0.0, 0.0, 0.0)
    direction: tuple = (1.0, 0.0, 0.0)
    diameter: float = 0.0    # WALL_PRESSURE: the disc's diameter, m (0: a point)

    def as_json(self):
        """The probe as sph.v1.Probe in the JSON mapping: {"name", "kind": {KIND: {parameters}}}."""
        params = {}
        if self.kind in (PRESSURE, WATER_HEIGHT):
            params["point"] = dict(zip("xyz", map(float, self.point)))
        elif self.kind == FRONT:
            params["direction"] = dict(zip("xyz", map(float, self.direction)))
        elif self.kind == WALL_PRESSURE:
            params["point"] = dict(zip("xyz", map(float, self.point)))
            params["diameter"] = float(self.diameter)
        return {"name": self.name, "kind": {self.kind: params}}


@dataclass
class Series:
    """Samples of every probe: times (s) and, per probe name, one value per time."""
    times: list = field(default_factory=list)
    values: dict = field(default_factory=dict)
    # The step replies' Diagnostics after each chunk (and at t = 0), whichever the source:
    # "time", "max_speed", "kinetic_energy", "max_density_error", "mean_density_error".
    diag: dict = field(default_factory=dict)

    def add_diag(self, d):
        for k in ("time", "max_speed", "kinetic_energy", "max_density_error", "mean_density_error"):
            self.diag.setdefault(k, []).append(getattr(d, k))

    def add(self, t, row):
        self.times.append(t)
        for k, v in row.items():
            self.values.setdefault(k, []).append(v)

    def get(self, name):
        return np.asarray(self.times), np.asarray(self.values[name])


# Unnormalised kernels of support radius 1 at q = r/h, 0 <= q (the normalisation cancels in every
# ratio used here), by the scene's name; the 2D/3D forms. A kernel the server has and this table
# has not is refused (FrameSource re-derives the probes independently of the server's code).
KERNEL_SHAPES = {
    # Monaghan & Lattanzio (1985)
    "KERNEL_CUBIC_SPLINE": lambda q: np.where(q <= 0.5, 6 * (q ** 3 - q ** 2) + 1,
                                              np.where(q < 1, 2 * (1 - q) ** 3, 0.0)),
    # Wendland (1995) C2
    "KERNEL_WENDLAND_C2": lambda q: np.where(q < 1, (1 - q) ** 4 * (1 + 4 * q), 0.0),
    # Wendland (1995) C4
    "KERNEL_WENDLAND_C4": lambda q: np.where(q < 1, (1 - q) ** 6 * (1 + 6 * q + 35 / 3 * q ** 2),
                                             0.0),
}


def kernel_shape(kind, q):
    """The kernel `kind` (a scene's name for it) at q = r/h, unnormalised."""
    if kind not in KERNEL_SHAPES:
        raise ValueError(f"the frames source does not know kernel {kind}; "
                         f"it knows {', '.join(KERNEL_SHAPES)} (use the probes source)")
    return KERNEL_SHAPES[kind](np.asarray(q, dtype=float))


def lattice_kernel_sum(kind, h, dx, dim):
    """sum_j W(x_j) over an infinite square lattice of pitch dx (unnormalised W): the server's
    lattice mass is m = rho0 / this sum, so a particle's volume is (rho0/rho)/this sum."""
    n = int(np.ceil(h / dx)) + 1
    axis = np.arange(-n, n + 1) * dx
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    r = np.sqrt(sum(g ** 2 for g in grids))
    return float(kernel_shape(kind, r / h).sum())


class FrameSource:
    """Evaluates the probes from downloaded fluid particles after each chunk."""
    name = "frames"

    def __init__(self, server):
        self.server = server

    def scene(self, scene, probes):
        unsupported = [p.name for p in probes if p.kind == WALL_PRESSURE]
        if unsupported:
            raise ValueError(f"probes {unsupported}: wall_pressure is measured by the server only "
                             "(--measure probes)")
        self.probes = probes
        self.kernel = scene.get("kernel", "KERNEL_CUBIC_SPLINE")
        self.rho0 = scene.get("fluid", {}).get("rest_density", 1000.0)
        g = scene.get("gravity", {"x": 0, "y": -9.81, "z": 0})
        g = np.array([g.get("x", 0.0), g.get("y", 0.0), g.get("z", 0.0)])
        dim = scene["dimension"]
        self.up = -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.eye(3)[dim - 1]
        return scene

    def start(self, session):
        f = session.facts
        self.dim, self.h, self.dx = f.dimension, f.support_radius, f.particle_spacing
        self.lo = np.array([session.scene.domain.lo.x, session.scene.domain.lo.y, session.scene.domain.lo.z])
        self.hi = np.array([session.scene.domain.hi.x, session.scene.domain.hi.y, session.scene.domain.hi.z])
        self.lattice_sum = lattice_kernel_sum(self.kernel, self.h, self.dx, self.dim)
        # FRONT counts a particle with at least 0.2 of an interior particle's neighbours.
        n = int(np.ceil(self.h / self.dx)) + 1
        axis = np.arange(-n, n + 1) * self.dx
        r = np.sqrt(sum(g ** 2 for g in np.meshgrid(*([axis] * self.dim), indexing="ij")))
        lattice_neighbors = int(((r > 0) & (r < self.h)).sum())
        self.min_neighbors = int(np.ceil(0.2 * lattice_neighbors - 1e-9))
        self.obstacles = [(np.array([b.box.lo.x, b.box.lo.y, b.box.lo.z])[:self.dim],
                           np.array([b.box.hi.x, b.box.hi.y, b.box.hi.z])[:self.dim])
                          for b in session.scene.obstacles]
        self.series = Series()
        self.session_name = session.name
        self._sample(session.diagnostics)

    def after_chunk(self, reply):
        self._sample(reply.diagnostics)

    def finish(self):
        return self.series

    def _sample(self, diag):
        pb = self.server.pb
        need = {p.kind for p in self.probes}
        arrays = {}
        if need & {PRESSURE, WATER_HEIGHT, FRONT}:
            fields = [pb.FIELD_POSITION]
            if need & {PRESSURE, WATER_HEIGHT}:
                fields += [pb.FIELD_DENSITY]
            if PRESSURE in need:
                fields += [pb.FIELD_PRESSURE]
            _, arrays = self.server.get_frame(self.session_name, fields)
            bad = [f for f, a in arrays.items() if not np.all(np.isfinite(a))]
            if bad:
                raise NonFiniteFrame(f"non-finite field(s) {bad} in the frame at t = {diag.time:.6g} s")
        x = arrays.get(pb.FIELD_POSITION)
        row = {}
        for p in self.probes:
            if p.kind == KINETIC_ENERGY:
                row[p.name] = diag.kinetic_energy
            elif p.kind == MAX_DENSITY_ERROR:
                row[p.name] = diag.max_density_error
            elif p.kind == MEAN_DENSITY_ERROR:
                row[p.name] = diag.mean_density_error
            elif p.kind == FRONT:
                d = np.asarray(p.direction[:self.dim], dtype=float)
                row[p.name] = self._front(x, d / np.linalg.norm(d))
            elif p.kind == PRESSURE:
                row[p.name] = self._pressure(x, arrays[pb.FIELD_DENSITY][:, 0],
                                             arrays[pb.FIELD_PRESSURE][:, 0], p.point)
            elif p.kind == WATER_HEIGHT:
                row[p.name] = self._water_height(x, p.point)
        self.series.add(diag.time, row)

    def _pressure(self, x, rho, p, point):
        """Shepard-normalised sum_j V_j p_j W / sum_j V_j W, V_j proportional to 1/rho_j."""
        r = np.linalg.norm(x - np.asarray(point[:self.dim]), axis=1)
        w = kernel_shape(self.kernel, r / self.h) / rho
        return float((w * p).sum() / w.sum()) if w.sum() > 0 else 0.0

    def _front(self, x, d):
        """max x . d over the particles with at least min_neighbors others within h; NaN when
        none has (the default min_neighbor_fraction, 0.2)."""
        key = x @ d
        for i in np.argsort(-key, kind="stable"):
            r2 = ((x - x[i]) ** 2).sum(axis=1)
            if int((r2 < self.h ** 2).sum()) - 1 >= self.min_neighbors:
                return float(key[i])
        return float("nan")

    def _water_height(self, x, point):
        """The top of the water column standing on the floor, on the vertical through point:
        with the rest-volume fraction sum_j (m_j/rho0) W (m_j taken as the lattice mass, so it
        is sum_j W / the lattice's sum), going up from the floor (the domain's lower bound along
        up, or the top of an obstacle the vertical meets below the point), the first position
        where it falls below 0.5, when it reaches 0.5 within h of the floor; the floor when the
        column is dry."""
        up = self.up[:self.dim]
        point = np.asarray(point[:self.dim], dtype=float)
        base = point - (point @ up) * up
        lo, hi = float(self.lo[:self.dim] @ up), float(self.hi[:self.dim] @ up)
        floor = lo
        axis = int(np.argmax(np.abs(up)))
        if np.count_nonzero(np.abs(up) > 1e-12) == 1:  # obstacles along an axis-aligned vertical
            for blo, bhi in self.obstacles:
                others = [k for k in range(self.dim) if k != axis]
                if all(blo[k] <= point[k] <= bhi[k] for k in others):
                    top = float(bhi[axis] if up[axis] > 0 else -blo[axis])
                    if top <= float(point @ up) + 1e-12:
                        floor = max(floor, top)
        rel = x - base
        along = rel @ up
        lateral = np.linalg.norm(rel - np.outer(along, up), axis=1)
        near = lateral < self.h
        if not near.any():
            return floor
        ds = self.dx / 8
        s = np.arange(floor, hi + 1e-12, ds)
        # Each particle reaches only the samples within h of it along the line.
        a, lat = along[near], lateral[near]
        offsets = np.arange(int(2 * self.h / ds) + 2)
        idx = np.floor((a - self.h - floor) / ds).astype(int)[:, None] + offsets[None, :]
        inside = (idx >= 0) & (idx < len(s))
        idx = np.clip(idx, 0, len(s) - 1)
        dist = np.sqrt(lat[:, None] ** 2 + (a[:, None] - s[idx]) ** 2)
        w = np.where(inside, kernel_shape(self.kernel, dist / self.h), 0.0)
        frac = np.zeros(len(s))
        np.add.at(frac, idx.ravel(), w.ravel())
        frac /= self.lattice_sum
        wet = frac >= 0.5
        start = np.nonzero(wet & (s <= floor + self.h))[0]
        if not len(start):
            return floor
        dry = np.nonzero(~wet[start[0]:])[0]
        return float(s[start[0] + dry[0] - 1]) if len(dry) else float(s[-1])


class ProbeSource:
    """Has the server measure the probes (Scene.probes) and reads them with GetProbes."""
    name = "probes"

    def __init__(self, server, every_steps=1):
        self.server = server
        self.every_steps = every_steps

    def scene(self, scene, probes):
        self.probes = probes
        scene = dict(scene)
        scene["probes"] = [p.as_json() for p in probes]
        scene["probe_every_steps"] = self.every_steps
        return scene

    def start(self, session):
        self.session_name = session.name
        self.series = Series()
        self.next_sample = 0
        self._pull()

    def after_chunk(self, reply):
        self._pull()

    def finish(self):
        return self.series

    def _pull(self):
        pb = self.server.pb
        while True:
            r = self.server.stub.GetProbes(
                pb.GetProbesRequest(name=self.session_name, since_sample=self.next_sample), timeout=60)
            s = r.samples
            if s.samples_dropped:
                raise RuntimeError(f"{s.samples_dropped} probe samples dropped")
            k = len(s.names)
            for i, t in enumerate(s.times):
                self.series.add(t, {n: s.values[i * k + j] for j, n in enumerate(s.names)})
            if r.next_sample == self.next_sample or not s.times:
                break
            self.next_sample = r.next_sample


def probes_supported(server):
    """True when the server accepts a scene with a probe and GetProbes returns its samples."""
    pb = server.pb
    scene = {"dimension": 2, "domain": {"lo": {}, "hi": {"x": 1, "y": 1}}, "particle_spacing": 0.1,
             "walls": {"reflect": {}},
             "fluid": {"equation_of_state": {"tait": {"sound_speed": 20}}},
             "fluid_blocks": [{"shape": {"box": {"lo": {}, "hi": {"x": 0.5, "y": 0.5}}}}],
             "probes": [Probe("ke", KINETIC_ENERGY).as_json()]}
    name = None
    try:
        name = server.stub.CreateSession(pb.CreateSessionRequest(
            scene=server.scene_from_dict(scene)), timeout=30).session.name
        server.stub.StepSession(pb.StepSessionRequest(name=name, steps=2), timeout=30)
        r = server.stub.GetProbes(pb.GetProbesRequest(name=name), timeout=30)
        return list(r.samples.names) == ["ke"] and len(r.samples.times) >= 2
    except server.grpc.RpcError:
        return False
    finally:
        if name:
            server.stub.DeleteSession(pb.DeleteSessionRequest(name=name), timeout=30)


def make_source(server, choice):
    """The series source for `choice` in {"frames", "probes", "auto"}."""
    if choice == "auto":
        choice = "probes" if probes_supported(server) else "frames"
    return ProbeSource(server) if choice == "probes" else FrameSource(server)
