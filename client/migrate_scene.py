#!/usr/bin/env python3
"""Converts a scene file of the first sph.v1.Scene layout (flat parameters beside an enum per
choice, until December 2026) to the current one (each choice a message naming its method, with
that method's own parameters; docs/scene_reference.md):

    python3 client/migrate_scene.py OLD.json > NEW.json      (or: ... OLD.json --in-place)

What changes:
  fluid.eos + gamma, tait_stiffness, sound_speed, linear_stiffness
      -> fluid.equation_of_state: {"tait": {gamma, stiffness, sound_speed}} | {"linear": {stiffness}}
  fluid.allow_negative_pressure          -> fluid.clamp_negative_pressure (its negation)
  fluid.viscosity + kinematic_viscosity, alpha, beta
      -> fluid.viscosity: {"none": {}} | {"laminar": {kinematic_viscosity}} | {"artificial": {alpha, beta}}
  fluid.density + density_diffusion      -> fluid.density: {"summation": {}} | {"continuity": {diffusion}}
  fluid.particle_shifting (> 0)          -> fluid.shifting: {coefficient}
  time_step.mode + dt, cfl, force_factor, viscous_factor, dt_min
      -> time_step: {"adaptive": {cfl, force_factor, viscous_factor, dt_max, dt_min}} | {"fixed": {dt}}
  boundary.walls + reflect_damping       -> walls: {"solid_particles": {}} | {"reflect": {damping}}
  boundary.solid_model, layers, no_slip  -> boundary: {model, layers, no_slip}
  fluid_blocks[].shape + box, center, radius
      -> fluid_blocks[].shape: {"box": {lo, hi}} | {"sphere": {center, radius}}
  fluid_blocks[].taylor_green_speed, taylor_green_wavelength -> fluid_blocks[].taylor_green
  probes[].kind + point, direction       -> probes[].kind: {"pressure": {point}} | {"front": {direction}} | ...
A 0 that meant "the default" in the old layout (rest_density, gamma, support_factor, cfl,
force_factor, viscous_factor, max_compression, probe_every_steps) is left out, since a value that
is set is now the scene's own. Both snake_case and lowerCamelCase names are read.
"""
import json
import re
import sys


def snake(name):
    return re.sub(r"(?<!^)([A-Z])", r"_\1", name).lower()


def snake_keys(obj):
    if isinstance(obj, dict):
        return {snake(k): snake_keys(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [snake_keys(v) for v in obj]
    return obj


def enum_name(value, prefix, default):
    """'VISCOSITY_LAMINAR' (or 2, or missing) -> 'laminar'."""
    if value is None or value == 0 or value == prefix + "UNSPECIFIED":
        return default
    if isinstance(value, dict):
        raise ValueError(f"{prefix}: a message {sorted(value)} where the first layout has an enum "
                         "(a scene of both layouts?)")
    if isinstance(value, int):
        raise ValueError(f"{prefix}: give the enum by name, not the number {value}")
    if not value.startswith(prefix):
        raise ValueError(f"{value}: not a {prefix}* value")
    return value[len(prefix):].lower()


def put_nonzero(out, key, value):
    if value not in (None, 0, 0.0):
        out[key] = value


def migrate_fluid(f):
    out = {}
    put_nonzero(out, "rest_density", f.pop("rest_density", None))
    eos = enum_name(f.pop("eos", None), "EQUATION_OF_STATE_", "tait")
    gamma, tait_b = f.pop("gamma", None), f.pop("tait_stiffness", None)
    c0, k = f.pop("sound_speed", None), f.pop("linear_stiffness", None)
    if eos == "tait":
        tait = {}
        put_nonzero(tait, "gamma", gamma)
        put_nonzero(tait, "stiffness", tait_b)
        put_nonzero(tait, "sound_speed", c0)
        out["equation_of_state"] = {"tait": tait}
    else:
        out["equation_of_state"] = {"linear": {"stiffness": k or 0}}
    if f.pop("allow_negative_pressure", False):
        out["clamp_negative_pressure"] = False
    visc = enum_name(f.pop("viscosity", None), "VISCOSITY_", "none")
    nu, alpha, beta = f.pop("kinematic_viscosity", 0), f.pop("alpha", 0), f.pop("beta", 0)
    if visc == "laminar":
        out["viscosity"] = {"laminar": {"kinematic_viscosity": nu}}
    elif visc == "artificial":
        av = {"alpha": alpha}
        put_nonzero(av, "beta", beta)
        out["viscosity"] = {"artificial": av}
    else:
        out["viscosity"] = {"none": {}}
    density = enum_name(f.pop("density", None), "DENSITY_METHOD_", "summation")
    delta = f.pop("density_diffusion", 0)
    if density == "continuity":
        cont = {}
        put_nonzero(cont, "diffusion", delta)
        out["density"] = {"continuity": cont}
    else:
        out["density"] = {"summation": {}}
    shift = f.pop("particle_shifting", 0)
    if shift:
        out["shifting"] = {"coefficient": shift}
    if f:
        raise ValueError(f"fluid: unknown fields {sorted(f)}")
    return out


def migrate_time_step(t):
    mode = enum_name(t.pop("mode", None), "TIME_STEP_MODE_", "adaptive")
    dt = t.pop("dt", 0)
    if mode == "fixed":
        for k in ("cfl", "force_factor", "viscous_factor", "dt_min"):
            t.pop(k, None)
        out = {"fixed": {"dt": dt}}
    else:
        a = {}
        for k in ("cfl", "force_factor", "viscous_factor"):
            put_nonzero(a, k, t.pop(k, None))
        put_nonzero(a, "dt_max", dt)
        put_nonzero(a, "dt_min", t.pop("dt_min", None))
        out = {"adaptive": a}
    if t:
        raise ValueError(f"time_step: unknown fields {sorted(t)}")
    return out


def migrate_boundary(b):
    walls = enum_name(b.pop("walls", None), "WALL_KIND_", "solid_particles")
    damping = b.pop("reflect_damping", None)
    if walls == "reflect":
        r = {}
        if damping is not None:
            r["damping"] = damping
        walls_out = {"reflect": r}
    else:
        walls_out = {"solid_particles": {}}
    boundary = {}
    model = b.pop("solid_model", None)
    if model not in (None, 0, "SOLID_MODEL_UNSPECIFIED"):
        boundary["model"] = model
    put_nonzero(boundary, "layers", b.pop("layers", None))
    if b.pop("no_slip", False):
        boundary["no_slip"] = True
    if b:
        raise ValueError(f"boundary: unknown fields {sorted(b)}")
    return walls_out, boundary


def migrate_block(b):
    shape = enum_name(b.pop("shape", None), "FLUID_SHAPE_", "box")
    box, center, radius = b.pop("box", None), b.pop("center", None), b.pop("radius", None)
    out = {}
    if shape == "sphere":
        out["shape"] = {"sphere": {"center": center or {}, "radius": radius or 0}}
    else:
        out["shape"] = {"box": box or {}}
    for k in ("velocity", "velocity_gradient", "spacing", "hydrostatic"):
        if k in b:
            out[k] = b.pop(k)
    speed, wavelength = b.pop("taylor_green_speed", 0), b.pop("taylor_green_wavelength", 0)
    if speed:
        tg = {"speed": speed}
        put_nonzero(tg, "wavelength", wavelength)
        out["taylor_green"] = tg
    if b:
        raise ValueError(f"fluid_blocks[]: unknown fields {sorted(b)}")
    return out


def migrate_probe(p):
    kind = enum_name(p.pop("kind", None), "PROBE_KIND_", None)
    point, direction = p.pop("point", None), p.pop("direction", None)
    out = {"name": p.pop("name", "")}
    if kind in ("pressure", "water_height"):
        out["kind"] = {kind: {"point": point or {}}}
    elif kind == "front":
        out["kind"] = {kind: {"direction": direction} if direction else {}}
    elif kind is not None:
        out["kind"] = {kind: {}}
    if p:
        raise ValueError(f"probes[]: unknown fields {sorted(p)}")
    return out


def is_current_layout(s):
    """Whether the (snake_case) scene dict `s` has a field only the current layout has: one is
    enough, since a scene may leave out every other choice."""
    fluid, time_step = s.get("fluid") or {}, s.get("time_step") or {}
    return ("walls" in s
            or any(k in fluid for k in ("equation_of_state", "clamp_negative_pressure", "shifting"))
            or isinstance(fluid.get("viscosity"), dict) or isinstance(fluid.get("density"), dict)
            or "adaptive" in time_step or "fixed" in time_step
            or "model" in (s.get("boundary") or {})
            or any(isinstance(b.get("shape"), dict) or "taylor_green" in b
                   for b in s.get("fluid_blocks") or [])
            or any(isinstance(p.get("kind"), dict) for p in s.get("probes") or []))


def migrate(scene):
    """The old-layout scene dict `scene` in the current layout (a new dict); a scene already in
    the current layout comes back unchanged (with snake_case names)."""
    s = snake_keys(scene)
    if is_current_layout(s):
        return s
    out = {}
    for k in ("dimension", "domain", "periodic", "particle_spacing"):
        if k in s:
            out[k] = s.pop(k)
    put_nonzero(out, "support_factor", s.pop("support_factor", None))
    for k in ("kernel", "gravity", "gravity_ramp_time"):
        if k in s:
            out[k] = s.pop(k)
    out["fluid"] = migrate_fluid(dict(s.pop("fluid", {})))
    out["time_step"] = migrate_time_step(dict(s.pop("time_step", {})))
    walls, boundary = migrate_boundary(dict(s.pop("boundary", {})))
    out["walls"] = walls
    if boundary:
        out["boundary"] = boundary
    monitor = s.pop("monitor", {})
    if monitor.get("max_compression"):
        out["monitor"] = {"max_compression": monitor["max_compression"]}
    out["fluid_blocks"] = [migrate_block(dict(b)) for b in s.pop("fluid_blocks", [])]
    if "obstacles" in s:
        out["obstacles"] = s.pop("obstacles")
    if "probes" in s:
        out["probes"] = [migrate_probe(dict(p)) for p in s.pop("probes")]
    put_nonzero(out, "probe_every_steps", s.pop("probe_every_steps", None))
    if s:
        raise ValueError(f"scene: unknown fields {sorted(s)}")
    return out


def dumps(obj, indent=0):
    """JSON with small objects (vectors, boxes) on one line, the rest indented by two."""
    flat = json.dumps(obj)
    if len(flat) + indent <= 96 or not isinstance(obj, (dict, list)):
        return flat
    pad = " " * (indent + 2)
    if isinstance(obj, dict):
        items = [f"{pad}{json.dumps(k)}: {dumps(v, indent + 2)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"
    items = [pad + dumps(v, indent + 2) for v in obj]
    return "[\n" + ",\n".join(items) + "\n" + " " * indent + "]"


def main(argv):
    if any(a in ("-h", "--help") for a in argv[1:]):
        print(__doc__.strip())
        return 0
    if len(argv) not in (2, 3) or (len(argv) == 3 and argv[2] != "--in-place"):
        print(__doc__.strip().split("\n\n")[1], file=sys.stderr)
        return 2
    path = argv[1]
    try:
        with open(path, encoding="utf-8") as f:
            scene = json.load(f)
    except OSError as e:
        print(f"{path}: {e.strerror or e}", file=sys.stderr)
        return 1
    except json.JSONDecodeError as e:
        print(f"{path}: not JSON: line {e.lineno} column {e.colno}: {e.msg}", file=sys.stderr)
        return 1
    except UnicodeDecodeError as e:
        print(f"{path}: not JSON: not UTF-8 text (byte {e.start}: {e.reason})", file=sys.stderr)
        return 1
    if not isinstance(scene, dict):
        kind = {list: "an array", str: "a string", bool: "a boolean"}.get(type(scene), "a number")
        print(f"{path}: not a scene: the JSON is {'null' if scene is None else kind}, not an object",
              file=sys.stderr)
        return 1
    try:
        text = dumps(migrate(scene)) + "\n"
    except ValueError as e:
        print(f"{path}: {e}", file=sys.stderr)
        return 1
    if len(argv) == 3:
        try:
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
        except OSError as e:
            print(f"{path}: cannot write: {e.strerror or e}", file=sys.stderr)
            return 1
    else:
        sys.stdout.write(text)
    return 0

if __name__ == "__main__":
    sys.exit(main(sys.argv))
