#!/usr/bin/python3
"""client/migrate_scene.py against the scene files of both layouts.

Usage: migrate_scene_test.py REPO_ROOT

tests/client/legacy_scenes/ holds the example scenes of the first layout as they were at
740c6e8 (client/scenes/*.json there); scenes/ holds them in the current layout, made by this
script (the two SPlisHSPlasH set-ups in scenes/benchmarks/ were written by hand afterwards and
have no old version; only scenes/*.json is compared here).
Checked here:
  (a) each legacy file migrates to its scenes/ file (as parsed JSON, and the command line writes
      the file's text byte for byte, to stdout and with --in-place);
  (b) the mappings one by one, on the legacy files and on small scenes: parameters moved into
      the method's message, allow_negative_pressure negated, an adaptive dt become dt_max, a 0
      that meant "the default" dropped while a 0 that was the client's stays, lowerCamelCase
      names read, enums by number refused;
  (c) a scene already in the current layout comes back unchanged (every scenes/ file, and small
      scenes that name only one choice);
  (d) an unknown field is an error naming it and where it is (and the command line exits 1);
  (e) with protoc and the Python protobuf module: every migrated file parses as sph.v1.Scene
      (google.protobuf.json_format.Parse), where the legacy file does not;
  (f) the command line: -h/--help print the usage and exit 0; a missing, unreadable or non-UTF-8
      file, a JSON syntax error ("FILE: not JSON: line L column C: ...") and JSON that is not an
      object are one line naming the file, exit 1.
Prints "migrate_scene: N passed, M failed" and exits non-zero on any failure.
"""
import copy
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else
                       os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
LEGACY = os.path.join(ROOT, "tests", "client", "legacy_scenes")
SCENES = os.path.join(ROOT, "scenes")
SCRIPT = os.path.join(ROOT, "client", "migrate_scene.py")
sys.path.insert(0, os.path.join(ROOT, "client"))
import migrate_scene  # noqa: E402

passed = 0
failed = 0


def check(name, ok, detail=""):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print(f"FAIL {name}" + (f": {detail}" if detail else ""))


def load(path):
    with open(path) as f:
        return json.load(f)


def migrated(scene):
    """migrate(scene), checking that it leaves its argument alone."""
    before = copy.deepcopy(scene)
    out = migrate_scene.migrate(scene)
    check("migrate leaves its argument unchanged", scene == before)
    return out


def get(d, path):
    """d at the dotted path ("a.b.0.c"), or KeyError."""
    for key in path.split("."):
        d = d[int(key)] if isinstance(d, list) else d[key]
    return d


def has(d, path):
    try:
        get(d, path)
        return True
    except (KeyError, IndexError, TypeError):
        return False


def refused(name, scene, *words):
    """migrate(scene) raises ValueError whose message holds every one of `words`."""
    try:
        out = migrate_scene.migrate(scene)
        check(name, False, f"no error; gave {out}")
    except ValueError as e:
        check(name, all(w in str(e) for w in words), f"{e!s} lacks one of {words}")


def old_scene(**parts):
    """A small scene of the first layout (a 2D box of fluid), with `parts` merged in."""
    s = {"dimension": 2, "domain": {"lo": {}, "hi": {"x": 1, "y": 1}}, "particle_spacing": 0.1,
         "fluid": {"eos": "EQUATION_OF_STATE_TAIT", "sound_speed": 20},
         "fluid_blocks": [{"shape": "FLUID_SHAPE_BOX", "box": {"lo": {}, "hi": {"x": 0.5, "y": 0.5}}}]}
    for k, v in parts.items():
        if isinstance(v, dict) and isinstance(s.get(k), dict):
            s[k] = {**s[k], **v}
        else:
            s[k] = v
    return s


def main():
    legacy = sorted(glob.glob(os.path.join(LEGACY, "*.json")))
    current = sorted(glob.glob(os.path.join(SCENES, "*.json")))
    names = [os.path.basename(p) for p in legacy]
    check("legacy scenes present", len(legacy) == 8, str(names))
    # The files written before the new layout each have their legacy version; a scene added
    # since (spheric_test2.json) was never in the old one.
    check("every legacy scene is still in scenes/ (scenes/benchmarks/ is not read)",
          set(names) <= {os.path.basename(p) for p in current},
          f"{[os.path.basename(p) for p in current]} vs {names}")

    # (a) each legacy file migrates to its scenes/ file.
    out = {}
    for path in legacy:
        name = os.path.basename(path)
        out[name] = migrated(load(path))
        check(f"(a) {name} migrates to scenes/{name}", out[name] == load(os.path.join(SCENES, name)),
              json.dumps(out[name]))
        r = subprocess.run([sys.executable, SCRIPT, path], capture_output=True, text=True, timeout=60)
        with open(os.path.join(SCENES, name)) as f:
            text = f.read()
        check(f"(a) migrate_scene.py {name} prints scenes/{name}", r.returncode == 0 and r.stdout == text,
              f"exit {r.returncode}: {r.stderr}")
    with tempfile.TemporaryDirectory() as tmp:
        copy_path = os.path.join(tmp, "taylor_green.json")
        shutil.copy(os.path.join(LEGACY, "taylor_green.json"), copy_path)
        r = subprocess.run([sys.executable, SCRIPT, copy_path, "--in-place"], capture_output=True,
                           text=True, timeout=60)
        with open(copy_path) as f, open(os.path.join(SCENES, "taylor_green.json")) as g:
            check("(a) --in-place rewrites the file", r.returncode == 0 and r.stdout == "" and
                  f.read() == g.read(), r.stderr)
        bad_path = os.path.join(tmp, "bad.json")
        with open(bad_path, "w") as f:
            json.dump(old_scene(colour="blue"), f)
        r = subprocess.run([sys.executable, SCRIPT, bad_path], capture_output=True, text=True, timeout=60)
        check("(d) the command line exits 1 naming the file and the field",
              r.returncode == 1 and r.stdout == "" and bad_path in r.stderr and "colour" in r.stderr,
              f"exit {r.returncode}: {r.stderr}")
        r = subprocess.run([sys.executable, SCRIPT], capture_output=True, text=True, timeout=60)
        check("usage: exit 2", r.returncode == 2 and "migrate_scene.py OLD.json" in r.stderr, r.stderr)

        # (f) the command line's help and its errors about the file.
        def run(*args):
            return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                                  timeout=60, cwd=tmp)

        for args in (["--help"], ["-h"], [os.path.join(LEGACY, "taylor_green.json"), "--help"]):
            r = run(*args)
            check(f"(f) {' '.join(args)}: the usage on stdout, exit 0",
                  r.returncode == 0 and r.stderr == "" and "migrate_scene.py OLD.json" in r.stdout and
                  "--in-place" in r.stdout, f"exit {r.returncode}: {r.stderr}")
        check("(f) --help opens no file named --help", not os.path.exists(os.path.join(tmp, "--help")))

        def one_line_error(name, r, *words):
            lines = r.stderr.splitlines()
            check(name, r.returncode == 1 and r.stdout == "" and len(lines) == 1 and
                  all(w in lines[0] for w in words), f"exit {r.returncode}: {r.stderr!r}")

        missing = os.path.join(tmp, "missing.json")
        one_line_error("(f) a missing file: one line naming it, exit 1", run(missing),
                       missing, "No such file")
        one_line_error("(f) a directory: one line naming it, exit 1", run(tmp), tmp, "directory")
        if os.geteuid() != 0:  # root reads a file of mode 000 anyway
            locked = os.path.join(tmp, "locked.json")
            shutil.copy(os.path.join(LEGACY, "taylor_green.json"), locked)
            os.chmod(locked, 0)
            one_line_error("(f) an unreadable file: one line naming it, exit 1", run(locked),
                           locked, "Permission denied")
        not_json = os.path.join(tmp, "not_json.json")
        with open(not_json, "w") as f:
            f.write('{\n  "dimension": 2,\n  "domain": {"lo": {}} "hi": {}\n}\n')
        one_line_error("(f) a JSON syntax error: FILE: not JSON: line L column C: ..., exit 1",
                       run(not_json), f"{not_json}: not JSON: line 3 column 24: Expecting ',' delimiter")
        empty = os.path.join(tmp, "empty.json")
        open(empty, "w").close()
        one_line_error("(f) an empty file is not JSON", run(empty), f"{empty}: not JSON: line 1 column 1: ")
        binary = os.path.join(tmp, "binary.json")
        with open(binary, "wb") as f:
            f.write(b"\xff\xfe{}")
        one_line_error("(f) a file that is not UTF-8 text", run(binary), f"{binary}: not JSON: not UTF-8")
        array = os.path.join(tmp, "array.json")
        with open(array, "w") as f:
            f.write("[1, 2]\n")
        one_line_error("(f) JSON that is not an object", run(array), f"{array}: not a scene", "array")

    # (b) the mappings, on the legacy files.
    dam = out["dam_break_2d.json"]
    old_dam = load(os.path.join(LEGACY, "dam_break_2d.json"))
    check("(b) alpha -> fluid.viscosity.artificial.alpha",
          old_dam["fluid"]["alpha"] == 0.02 and get(dam, "fluid.viscosity.artificial.alpha") == 0.02
          and "alpha" not in dam["fluid"], json.dumps(dam["fluid"]))
    check("(b) beta 0 (the default) left out", old_dam["fluid"].get("beta") == 0 and
          not has(dam, "fluid.viscosity.artificial.beta"))
    check("(b) eos TAIT + gamma, sound_speed -> equation_of_state.tait",
          dam["fluid"]["equation_of_state"] == {"tait": {"gamma": 7, "sound_speed": 62.64}})
    check("(b) walls SOLID_PARTICLES -> walls.solid_particles, solid_model -> boundary.model",
          dam["walls"] == {"solid_particles": {}} and dam["boundary"] == {"model": "SOLID_MODEL_REST_DENSITY"})
    check("(b) probes: kind and point -> kind.water_height.point, direction -> kind.front.direction",
          get(dam, "probes.1.kind") == {"water_height": {"point": {"x": 0.04, "y": 0, "z": 0}}} and
          get(dam, "probes.0.kind") == {"front": {"direction": {"x": 1, "y": 0, "z": 0}}} and
          get(dam, "probes.3.kind") == {"kinetic_energy": {}} and
          [p["name"] for p in dam["probes"]] == [p["name"] for p in old_dam["probes"]])
    check("(b) the adaptive step's factors kept", dam["time_step"] ==
          {"adaptive": {"cfl": 0.4, "force_factor": 0.25, "viscous_factor": 0.125}})
    tg = out["taylor_green.json"]
    check("(b) allow_negative_pressure true -> clamp_negative_pressure false",
          tg["fluid"].get("clamp_negative_pressure") is False and
          "allow_negative_pressure" not in tg["fluid"])
    check("(b) clamping (allow_negative_pressure unset) -> no clamp_negative_pressure",
          "clamp_negative_pressure" not in dam["fluid"])
    check("(b) particle_shifting -> fluid.shifting.coefficient", tg["fluid"].get("shifting") == {"coefficient": 4})
    check("(b) density CONTINUITY + density_diffusion -> density.continuity.diffusion",
          tg["fluid"]["density"] == {"continuity": {"diffusion": 0.1}})
    check("(b) taylor_green_speed, _wavelength -> fluid_blocks[].taylor_green",
          tg["fluid_blocks"][0]["taylor_green"] == {"speed": 1, "wavelength": 1} and
          not any(k.startswith("taylor_green_") for k in tg["fluid_blocks"][0]))
    check("(b) no boundary in the fully periodic scene", "boundary" not in tg)
    drop = out["elliptical_drop.json"]
    check("(b) shape SPHERE + center, radius -> shape.sphere",
          drop["fluid_blocks"][0]["shape"] == {"sphere": {"center": {"x": 0, "y": 0, "z": 0}, "radius": 1}})
    check("(b) walls REFLECT + reflect_damping -> walls.reflect.damping",
          drop["walls"] == {"reflect": {"damping": 0.3}} and "boundary" not in drop)
    check("(b) laminar viscosity + no_slip", get(out["poiseuille.json"], "fluid.viscosity") ==
          {"laminar": {"kinematic_viscosity": 0.1}} and
          get(out["poiseuille.json"], "boundary.no_slip") is True)

    # (b) the mappings, on small scenes.
    m = migrated(old_scene(time_step={"mode": "TIME_STEP_MODE_ADAPTIVE", "dt": 1e-3, "dt_min": 1e-7}))
    check("(b) an adaptive step's dt -> dt_max", m["time_step"] == {"adaptive": {"dt_max": 1e-3, "dt_min": 1e-7}},
          json.dumps(m["time_step"]))
    m = migrated(old_scene(time_step={"dt": 2e-3}))
    check("(b) dt without a mode (adaptive, the default) -> dt_max", m["time_step"] == {"adaptive": {"dt_max": 2e-3}})
    m = migrated(old_scene(time_step={"mode": "TIME_STEP_MODE_FIXED", "dt": 1e-4, "cfl": 0.3, "dt_min": 1e-9}))
    check("(b) a fixed step keeps only dt", m["time_step"] == {"fixed": {"dt": 1e-4}}, json.dumps(m["time_step"]))
    m = migrated(old_scene(support_factor=0, fluid={"rest_density": 0, "gamma": 0, "tait_stiffness": 0},
                           time_step={"cfl": 0, "force_factor": 0, "viscous_factor": 0, "dt": 0},
                           monitor={"max_compression": 0}, probe_every_steps=0,
                           boundary={"layers": 0, "solid_model": "SOLID_MODEL_UNSPECIFIED"}))
    check("(b) zeros that meant the default are left out",
          "support_factor" not in m and "rest_density" not in m["fluid"] and
          m["fluid"]["equation_of_state"] == {"tait": {"sound_speed": 20}} and
          m["time_step"] == {"adaptive": {}} and "monitor" not in m and "probe_every_steps" not in m
          and "boundary" not in m, json.dumps(m))
    m = migrated(old_scene(support_factor=3, monitor={"max_compression": 2}, probe_every_steps=5,
                           boundary={"layers": 2}))
    check("(b) values that are set are kept", m.get("support_factor") == 3 and
          m.get("monitor") == {"max_compression": 2} and m.get("probe_every_steps") == 5 and
          m.get("boundary") == {"layers": 2}, json.dumps(m))
    m = migrated(old_scene(boundary={"walls": "WALL_KIND_REFLECT", "reflect_damping": 0}))
    check("(b) reflect_damping 0 (optional: the client's 0) stays",
          m["walls"] == {"reflect": {"damping": 0}}, json.dumps(m["walls"]))
    m = migrated(old_scene(boundary={"walls": "WALL_KIND_REFLECT"}))
    check("(b) reflect walls without a damping -> walls.reflect {}", m["walls"] == {"reflect": {}})
    m = migrated(old_scene(boundary={"solid_model": "SOLID_MODEL_AKINCI", "no_slip": False}))
    check("(b) solid_model AKINCI -> boundary.model, no_slip false left out",
          m["boundary"] == {"model": "SOLID_MODEL_AKINCI"} and m["walls"] == {"solid_particles": {}})
    m = migrated(old_scene(fluid={"eos": "EQUATION_OF_STATE_LINEAR", "sound_speed": 0, "linear_stiffness": 400,
                                  "viscosity": "VISCOSITY_ARTIFICIAL", "alpha": 0.1, "beta": 0.5}))
    check("(b) eos LINEAR + linear_stiffness -> equation_of_state.linear.stiffness; alpha and beta",
          m["fluid"]["equation_of_state"] == {"linear": {"stiffness": 400}} and
          m["fluid"]["viscosity"] == {"artificial": {"alpha": 0.1, "beta": 0.5}}, json.dumps(m["fluid"]))
    m = migrated(old_scene(fluid={"viscosity": "VISCOSITY_NONE", "kinematic_viscosity": 0}))
    check("(b) viscosity NONE -> viscosity.none, density default -> density.summation",
          m["fluid"]["viscosity"] == {"none": {}} and m["fluid"]["density"] == {"summation": {}})
    m = migrated(old_scene(probes=[{"name": "p", "kind": "PROBE_KIND_PRESSURE", "point": {"x": 0.2, "y": 0.1},
                                    "direction": {"x": 1}},
                                   {"name": "f", "kind": "PROBE_KIND_FRONT"},
                                   {"name": "e", "kind": "PROBE_KIND_MEAN_DENSITY_ERROR"}]))
    check("(b) probes: a pressure probe keeps its point only; a front without direction; no-parameter kinds",
          [p["kind"] for p in m["probes"]] ==
          [{"pressure": {"point": {"x": 0.2, "y": 0.1}}}, {"front": {}}, {"mean_density_error": {}}],
          json.dumps(m["probes"]))
    camel = {"dimension": 2, "domain": {"lo": {}, "hi": {"x": 1, "y": 1}}, "particleSpacing": 0.1,
             "supportFactor": 2.5, "gravityRampTime": 0.5,
             "fluid": {"restDensity": 1, "soundSpeed": 20, "allowNegativePressure": True,
                       "viscosity": "VISCOSITY_LAMINAR", "kinematicViscosity": 0.01,
                       "density": "DENSITY_METHOD_CONTINUITY", "densityDiffusion": 0.1,
                       "particleShifting": 2},
             "timeStep": {"forceFactor": 0.2, "dtMin": 1e-8},
             "boundary": {"walls": "WALL_KIND_REFLECT", "reflectDamping": 0.5, "solidModel": "SOLID_MODEL_AKINCI",
                          "noSlip": True},
             "fluidBlocks": [{"box": {"lo": {}, "hi": {"x": 0.5, "y": 0.5}}, "taylorGreenSpeed": 1,
                              "taylorGreenWavelength": 0.5, "velocityGradient": [0] * 9}],
             "probes": [{"name": "h", "kind": "PROBE_KIND_WATER_HEIGHT", "point": {"x": 0.5}}],
             "probeEverySteps": 3}
    m = migrated(camel)
    want = {"dimension": 2, "domain": {"lo": {}, "hi": {"x": 1, "y": 1}}, "particle_spacing": 0.1,
            "support_factor": 2.5, "gravity_ramp_time": 0.5,
            "fluid": {"rest_density": 1, "equation_of_state": {"tait": {"sound_speed": 20}},
                      "clamp_negative_pressure": False,
                      "viscosity": {"laminar": {"kinematic_viscosity": 0.01}},
                      "density": {"continuity": {"diffusion": 0.1}}, "shifting": {"coefficient": 2}},
            "time_step": {"adaptive": {"force_factor": 0.2, "dt_min": 1e-8}},
            "walls": {"reflect": {"damping": 0.5}},
            "boundary": {"model": "SOLID_MODEL_AKINCI", "no_slip": True},
            "fluid_blocks": [{"shape": {"box": {"lo": {}, "hi": {"x": 0.5, "y": 0.5}}},
                              "velocity_gradient": [0] * 9, "taylor_green": {"speed": 1, "wavelength": 0.5}}],
            "probes": [{"name": "h", "kind": {"water_height": {"point": {"x": 0.5}}}}],
            "probe_every_steps": 3}
    check("(b) lowerCamelCase names are read", m == want, json.dumps(m))
    refused("(b) an enum by number is refused", old_scene(fluid={"viscosity": 2}), "VISCOSITY_", "by name", "2")
    refused("(b) an enum of another type is refused", old_scene(fluid={"viscosity": "WALL_KIND_REFLECT"}),
            "WALL_KIND_REFLECT", "VISCOSITY_")

    # (c) the current layout comes back unchanged.
    for path in current:
        scene = load(path)
        check(f"(c) scenes/{os.path.basename(path)} unchanged", migrated(scene) == scene)
    for name, m in out.items():
        check(f"(c) migrating migrated {name} again changes nothing", migrated(m) == m)
    minimal = {"dimension": 2, "domain": {"lo": {}, "hi": {"x": 1, "y": 1}}, "particle_spacing": 0.1,
               "fluid_blocks": [{"shape": {"box": {"lo": {}, "hi": {"x": 0.5, "y": 0.5}}}}]}
    for what, extra in (("a box shape only", {}),
                        ("fluid.viscosity only", {"fluid": {"viscosity": {"laminar": {"kinematic_viscosity": 1}}}}),
                        ("fluid.density only", {"fluid": {"density": {"continuity": {}}}}),
                        ("fluid.clamp_negative_pressure only", {"fluid": {"clamp_negative_pressure": False}}),
                        ("time_step.fixed only", {"time_step": {"fixed": {"dt": 1e-4}}}),
                        ("boundary.model only", {"boundary": {"model": "SOLID_MODEL_AKINCI"}}),
                        ("a probe kind only", {"probes": [{"name": "k", "kind": {"kinetic_energy": {}}}]})):
        scene = {**copy.deepcopy(minimal), **extra}
        try:
            m = migrate_scene.migrate(scene)
            check(f"(c) a current-layout scene with {what} unchanged", m == scene, json.dumps(m))
        except Exception as e:  # noqa: BLE001 - any failure of migrate is this check's failure
            check(f"(c) a current-layout scene with {what} unchanged", False, f"{type(e).__name__}: {e}")
    check("(c) lowerCamelCase names of the current layout become snake_case",
          migrate_scene.migrate({"particleSpacing": 0.1, "walls": {"solidParticles": {}}}) ==
          {"particle_spacing": 0.1, "walls": {"solid_particles": {}}})

    # (d) unknown fields name themselves and where they are.
    refused("(d) unknown scene field", old_scene(colour="blue"), "scene", "colour")
    refused("(d) unknown fluid field", old_scene(fluid={"sound_sped": 20}), "fluid", "sound_sped")
    refused("(d) unknown time_step field", old_scene(time_step={"dt_maxx": 1}), "time_step", "dt_maxx")
    refused("(d) unknown boundary field", old_scene(boundary={"layer": 2}), "boundary", "layer")
    refused("(d) unknown fluid block field",
            old_scene(fluid_blocks=[{"shape": "FLUID_SHAPE_SPHERE", "radius": 1, "radiuss": 1}]),
            "fluid_blocks[]", "radiuss")
    refused("(d) unknown probe field",
            old_scene(probes=[{"name": "p", "kind": "PROBE_KIND_PRESSURE", "pointt": {}}]), "probes[]", "pointt")
    refused("(d) unknown camelCase field, named in snake_case", old_scene(fluid={"soundSped": 20}), "sound_sped")

    # (e) the migrated files parse as the current sph.v1.Scene.
    try:
        from google.protobuf import json_format
    except ImportError:
        json_format = None
    protoc = shutil.which("protoc")
    if json_format is None or protoc is None:
        print(f"SKIP (e): {'protoc' if protoc is None else 'google.protobuf'} not available")
    else:
        with tempfile.TemporaryDirectory() as gen:
            proto_dir = os.path.join(ROOT, "proto")
            subprocess.run([protoc, f"-I{proto_dir}", f"--python_out={gen}",
                            os.path.join(proto_dir, "sph", "v1", "scene.proto")], check=True)
            for d in ("sph", "sph/v1"):
                open(os.path.join(gen, d, "__init__.py"), "a").close()
            sys.path.insert(0, gen)
            from sph.v1 import scene_pb2
            for path in legacy:
                name = os.path.basename(path)
                try:
                    msg = json_format.Parse(json.dumps(out[name]), scene_pb2.Scene())
                    check(f"(e) migrated {name} parses", msg.dimension in (2, 3) and len(msg.fluid_blocks) > 0)
                except json_format.ParseError as e:
                    check(f"(e) migrated {name} parses", False, str(e))
                try:
                    json_format.Parse(json.dumps(load(path)), scene_pb2.Scene())
                    check(f"(e) legacy {name} does not parse as the current Scene", False)
                except json_format.ParseError:
                    check(f"(e) legacy {name} does not parse as the current Scene", True)
            for path in current:
                try:
                    json_format.Parse(json.dumps(load(path)), scene_pb2.Scene())
                    check(f"(e) scenes/{os.path.basename(path)} parses", True)
                except json_format.ParseError as e:
                    check(f"(e) scenes/{os.path.basename(path)} parses", False, str(e))
            tg = json_format.Parse(json.dumps(out["taylor_green.json"]), scene_pb2.Scene())
            check("(e) clamp_negative_pressure false is set (optional), not left at the default",
                  tg.fluid.HasField("clamp_negative_pressure") and not tg.fluid.clamp_negative_pressure)
            check("(e) the choices parse as their methods",
                  tg.fluid.equation_of_state.WhichOneof("kind") == "tait" and
                  tg.fluid.viscosity.WhichOneof("kind") == "laminar" and
                  tg.fluid.density.WhichOneof("kind") == "continuity" and
                  tg.time_step.WhichOneof("kind") == "adaptive" and
                  tg.fluid_blocks[0].shape.WhichOneof("kind") == "box" and
                  tg.fluid_blocks[0].taylor_green.speed == 1)
            m = json_format.Parse(json.dumps(migrated(old_scene(fluid={"gamma": 0}))), scene_pb2.Scene())
            check("(e) a dropped default-zero is not set", m.fluid.equation_of_state.HasField("tait") and
                  not m.fluid.equation_of_state.tait.HasField("gamma"))
            m = json_format.Parse(json.dumps(migrated(camel)), scene_pb2.Scene())
            check("(e) the migrated camelCase scene parses", m.walls.reflect.damping == 0.5 and
                  m.probes[0].kind.WhichOneof("kind") == "water_height")

    print(f"migrate_scene: {passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
