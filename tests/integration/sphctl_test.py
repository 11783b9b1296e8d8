#!/usr/bin/python3
"""sphctl against the real sphd on a loopback port: every command, --json output parsed and
checked, frames read back by VTK's own readers (Debian's python3-vtk9), bad input and the
documented exit codes, and a short `run` of every example scene.

usage: sphctl_test.py SPHD SPHCTL SCENES_DIR
"""
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

SPHD, SPHCTL, SCENES = sys.argv[1], sys.argv[2], sys.argv[3]
WORK = tempfile.mkdtemp(prefix="sphctl-test-")
failures = []
passed = 0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print("FAIL:", what, file=sys.stderr)


class Server:
    def __init__(self, *args, env=None):
        self.port_file = os.path.join(WORK, f"port-{time.time_ns()}")
        self.log = open(os.path.join(WORK, "sphd.log"), "a")
        e = dict(os.environ)
        e.update(env or {})
        self.proc = subprocess.Popen([SPHD, "--listen", "127.0.0.1:0", "--port_file",
                                      self.port_file, *args], stdout=self.log, stderr=self.log,
                                     env=e)
        for _ in range(1000):
            if os.path.exists(self.port_file) and open(self.port_file).read().strip():
                break
            time.sleep(0.01)
        self.address = "127.0.0.1:" + open(self.port_file).read().strip()

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(timeout=15)


def ctl(server, *args, json_out=False, env=None, stdin=None):
    cmd = [SPHCTL, "--server", server.address if server else "127.0.0.1:1"]
    if json_out:
        cmd.append("--json")
    r = subprocess.run(cmd + list(args), capture_output=True, timeout=300, env=env)
    return r


def json_lines(r):
    return [json.loads(l) for l in r.stdout.decode().splitlines() if l.strip()]


def on_tty(cmd):
    """Runs cmd with stderr on a pseudo-terminal; returns (exit code, stderr bytes, stdout)."""
    import pty
    master, slave = pty.openpty()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    tty = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        tty += chunk
    out = p.communicate(timeout=120)[0]
    os.close(master)
    return p.returncode, tty, out


def read_vtp(path):
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
    rd = vtkXMLPolyDataReader()
    rd.SetFileName(path)
    rd.Update()
    return rd.GetOutput()


def vtp_arrays(path):
    pd = read_vtp(path)
    names = {pd.GetPointData().GetArrayName(i) for i in range(pd.GetPointData().GetNumberOfArrays())}
    return pd.GetNumberOfPoints(), names


def help_checks():
    """Per-command help, the global list, and sphd --help without the build machine's paths."""
    r = subprocess.run([SPHCTL, "--help"], capture_output=True, timeout=30)
    text = r.stdout.decode()
    commands = [l.split()[0] for l in text.split("commands:\n")[1].split("\n\n")[0].splitlines()
                if l.startswith("  ") and not l.startswith("   ")]
    check(r.returncode == 0 and len(commands) == 17 and "run" in commands and "view" in commands,
          f"sphctl --help lists the commands: {commands}")
    for c in commands:
        for flag in ("--help", "-h"):
            r = subprocess.run([SPHCTL, c, flag], capture_output=True, timeout=30)
            out = r.stdout.decode()
            check(r.returncode == 0 and out.startswith(f"usage: sphctl [global flags] {c}") and
                  "\nexample:\n  sphctl " in out and "commands:" not in out,
                  f"sphctl {c} {flag}: {r.returncode} {out[:200]} {r.stderr[:200]}")
    r = subprocess.run([SPHCTL, "run", "-h"], capture_output=True, timeout=30)
    out = r.stdout.decode()
    check(all(f in out for f in ("--until S", "--every S", "--keep", "--probes FILE", "--fields F")),
          f"run -h lists run's flags with docs: {out}")
    r2 = subprocess.run([SPHCTL, "help", "run"], capture_output=True, timeout=30)
    check(r2.returncode == 0 and r2.stdout == r.stdout, "sphctl help run = sphctl run -h")
    r = subprocess.run([SPHCTL, "list", "--fields", "x"], capture_output=True, timeout=30)
    check(r.returncode == 2 and b"list: unknown flag --fields (see sphctl list --help)" in r.stderr,
          f"a flag of another command: {r.returncode} {r.stderr}")
    # sphd --help: abseil's flag listing names the file as the source tree does.
    root = os.path.dirname(os.path.abspath(SCENES))
    r = subprocess.run([SPHD, "--help"], capture_output=True, timeout=30)
    text = (r.stdout + r.stderr).decode()
    check("--listen" in text and "Flags from server/app/sphd_main.cc:" in text and
          root not in text and not re.search(r"Flags from /", text),
          f"sphd --help shows no build path: {[l for l in text.splitlines() if 'Flags from' in l]}")


def interrupt_run(srv, scene, *extra):
    """Starts a long `run --json`, waits for its first frame, sends SIGINT; returns
    (exit code, stderr, stdout lines)."""
    p = subprocess.Popen([SPHCTL, "--server", srv.address, "--json", "run", scene, "--until", "50",
                          "--every", "0.002", "--out", os.path.join(WORK, "interrupted"), *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = p.stdout.readline()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    lines = [json.loads(l) for l in (first + out).decode().splitlines() if l.strip()]
    return p.returncode, err.decode(), lines


def main():
    help_checks()
    srv = Server()
    scene = os.path.join(SCENES, "dam_break_2d.json")

    r = ctl(srv, "health")
    check(r.returncode == 0 and b"SERVING" in r.stdout, f"health: {r.returncode} {r.stdout}")
    r = ctl(srv, "health", json_out=True)
    check(json_lines(r)[0].get("status") == "SERVING", f"health --json: {r.stdout}")

    r = ctl(srv, "info", json_out=True)
    info = json_lines(r)[0]
    check(r.returncode == 0 and info["version"] and info["limits"]["max_sessions"] == 64,
          f"info: {r.stdout}")
    choices = {c["field"]: c["options"] for c in info.get("scene_choices", [])}
    check(choices.get("fluid.viscosity", [])[:1] == ["none"] and
          "laminar" in choices.get("fluid.viscosity", []) and
          choices.get("kernel", [])[:1] == ["KERNEL_CUBIC_SPLINE"] and
          "reflect" in choices.get("walls", []) and
          not {"kernels", "viscosities", "equations_of_state", "wall_kinds"} & set(info),
          f"info scene_choices: {info.get('scene_choices')}")
    r = ctl(srv, "info")
    lines = r.stdout.decode().splitlines()
    check(r.returncode == 0 and lines and lines[0].startswith("sphd ") and "; auth " in lines[0] and
          "scene choices:" in lines and
          f"  fluid.viscosity: {', '.join(choices['fluid.viscosity'])}" in lines and
          f"  kernel: {', '.join(choices['kernel'])}" in lines and
          len([l for l in lines if l.startswith("  ")]) == len(choices),
          f"info (plain) lists the scene choices, one a line: {r.stdout}")

    r = ctl(srv, "create", scene, json_out=True)
    s = json_lines(r)[0]
    name = s["name"]
    check(r.returncode == 0 and name.startswith("sessions/"), f"create: {r.stdout} {r.stderr}")
    check(int(s["facts"]["num_fluid"]) == 5000, f"create facts: {s['facts']}")
    r = ctl(srv, "create", scene)
    check(r.stdout.decode().strip().startswith("sessions/"), "create prints the name")
    check(b"warning" not in r.stderr, f"the example keeps the recipe: {r.stderr}")
    # A scene that leaves the recipe (docs/recipe.md) is created, with its warnings on stderr and
    # in the facts.
    with open(scene) as f:
        off_recipe = json.load(f)
    off_recipe["fluid"]["viscosity"] = {"artificial": {"alpha": 0.5}}
    off_path = os.path.join(tempfile.mkdtemp(), "alpha.json")
    with open(off_path, "w") as f:
        json.dump(off_recipe, f)
    r = ctl(srv, "create", off_path, json_out=True)
    warned = json_lines(r)[0]
    check(r.returncode == 0 and
          f"sphctl: {off_path}: warning: fluid.viscosity.artificial.alpha: 0.5 is outside".encode()
          in r.stderr and
          warned["facts"]["warnings"][0].startswith("fluid.viscosity.artificial.alpha"),
          f"create warns off the recipe: {r.returncode} {r.stderr} {warned.get('facts')}")
    ctl(srv, "delete", warned["name"])

    r = ctl(srv, "list", json_out=True)
    names = [x["name"] for x in json_lines(r)]
    check(r.returncode == 0 and name in names and len(names) == 2, f"list: {names}")

    r = ctl(srv, "get", name, json_out=True)
    got = json_lines(r)[0]
    check(got["name"] == name, "get --json")
    # Step 0 of an adaptive scene names the criterion of its first step, not FIXED.
    check(got["diagnostics"]["dt_reason"] == "DT_REASON_ACOUSTIC" and
          got["facts"]["initial_dt_reason"] == "DT_REASON_ACOUSTIC",
          f"step 0's dt reason: {got['diagnostics']['dt_reason']} {got['facts']['initial_dt_reason']}")
    # --json writes int64 fields as numbers, as the lines sphctl makes itself.
    check(type(got["facts"]["num_fluid"]) is int and type(got["diagnostics"]["step"]) is int and
          type(got["facts"]["estimated_bytes"]) is int,
          f"int64 as JSON numbers: {got['facts']['num_fluid']!r} {got['diagnostics']['step']!r}")
    # A bare id is a name, as restore and fork take it.
    r = ctl(srv, "get", name.split("/", 1)[1], json_out=True)
    check(r.returncode == 0 and json_lines(r)[0]["name"] == name, f"get ID: {r.returncode} {r.stderr}")

    r = ctl(srv, "step", name, "--steps", "10", json_out=True)
    st = json_lines(r)[0]
    check(r.returncode == 0 and st["steps_taken"] == 10 and st["diagnostics"]["step"] == 10,
          f"step: {r.stdout} {r.stderr}")
    r = ctl(srv, "step", name, "--until", "0.01", json_out=True)
    check(abs(json_lines(r)[0]["diagnostics"]["time"] - 0.01) < 1e-12, "step --until")

    # probes: dam_break_2d.json samples its four probes every 10 steps.
    probe_names = ["front", "height_back_wall", "p_back_wall", "kinetic_energy"]
    now = int(json_lines(ctl(srv, "get", name, json_out=True))[0]["diagnostics"]["step"])
    want = list(range(0, now + 1, 10))
    r = ctl(srv, "probes", name)
    rows = [l.split() for l in r.stdout.decode().splitlines()]
    check(r.returncode == 0 and rows and rows[0] == ["step", "time"] + probe_names,
          f"probes table header: {r.returncode} {rows[:1]} {r.stderr}")
    check([int(x[0]) for x in rows[1:]] == want, f"probes table steps: {rows[1:3]} vs {want[:2]}")
    check(all(0.9 < float(x[2]) < 1.5 for x in rows[1:]), "probes table: the front near x = 1 m")
    r = ctl(srv, "probes", name, "--since", "2", json_out=True)
    p = json_lines(r)[0] if r.returncode == 0 else {}
    check(p.get("names") == probe_names and int(p.get("first_sample", 0)) == 2 and
          [int(x) for x in p.get("steps", [])] == want[2:] and
          len(p.get("values", [])) == 4 * len(want[2:]), f"probes --since --json: {r.stdout[:300]}")
    probes_csv = os.path.join(WORK, "probes.csv")
    r = ctl(srv, "probes", name, "--csv", probes_csv)
    rows = open(probes_csv).read().splitlines() if r.returncode == 0 else []
    check(rows and rows[0] == "step,time," + ",".join(probe_names) and len(rows) == 1 + len(want),
          f"probes --csv: {r.returncode} {r.stderr} {rows[:2]}")
    r = ctl(srv, "probes", "sessions/nosuch")
    check(r.returncode == 3, f"probes of an unknown session: {r.returncode}")
    r = ctl(srv, "probes", name, "--since", "-1")
    check(r.returncode == 2, f"probes --since -1: {r.returncode}")

    # stream: vtp frames and a pvd collection, read back by VTK.
    out = os.path.join(WORK, "stream")
    r = ctl(srv, "stream", name, "--every-steps", "5", "--frames", "3", "--format", "vtp",
            "--fields", "position,velocity,density", "--out", out, json_out=True)
    lines = json_lines(r)
    check(r.returncode == 0 and len(lines) == 3, f"stream: {r.returncode} {r.stdout} {r.stderr}")
    check(r.stderr == b"", f"nothing but results when stderr is not a terminal: {r.stderr}")
    check([l["frame"] for l in lines] == [0, 1, 2], "stream frame numbers")
    # With stderr on a terminal, a progress bar (simulated time, frames, steps/s) goes there,
    # for a stream and for a long step.
    rc, tty, _ = on_tty([SPHCTL, "--server", srv.address, "stream", name, "--every-steps", "5",
                         "--frames", "3", "--until", "10", "--out", os.path.join(WORK, "tty")])
    check(rc == 0 and b"steps/s" in tty and b"frames 3" in tty, f"progress bar: {tty[-200:]}")
    rc, tty, step_out = on_tty([SPHCTL, "--server", srv.address, "step", name, "--steps", "100"])
    check(rc == 0 and b"steps/s" in tty and step_out.startswith(b"100 steps"),
          f"step progress: {tty[-200:]} {step_out}")
    pd = read_vtp(os.path.join(out, os.path.basename(lines[-1]["file"])))
    check(pd.GetNumberOfPoints() == 5000, f"vtp points: {pd.GetNumberOfPoints()}")
    arrays = {pd.GetPointData().GetArrayName(i) for i in range(pd.GetPointData().GetNumberOfArrays())}
    check(arrays == {"velocity", "density"}, f"vtp arrays: {arrays}")
    dens = pd.GetPointData().GetArray("density")
    check(all(500 < dens.GetValue(i) < 1500 for i in range(0, 5000, 97)), "vtp density values")
    bounds = pd.GetBounds()
    check(bounds[0] >= -0.05 and bounds[1] <= 5.05 and bounds[2] >= -0.05, f"vtp bounds {bounds}")
    pvd = ET.parse(os.path.join(out, "frames.pvd")).getroot()
    steps = pvd.findall(".//DataSet")
    check(len(steps) == 3 and all(os.path.exists(os.path.join(out, d.get("file"))) for d in steps),
          "pvd lists the 3 frames")
    times = [float(d.get("timestep")) for d in steps]
    check(times == sorted(times) and times[0] >= 0.01 - 1e-9, f"pvd times {times}")

    # snapshot: ply (VTK's PLY reader), csv, png, raw.
    ply = os.path.join(WORK, "snap.ply")
    r = ctl(srv, "snapshot", name, "--fields", "position,velocity", "--out", ply)
    from vtkmodules.vtkIOPLY import vtkPLYReader
    pr = vtkPLYReader()
    pr.SetFileName(ply)
    pr.Update()
    check(r.returncode == 0 and pr.GetOutput().GetNumberOfPoints() == 5000,
          f"ply: {r.returncode} {r.stderr} {pr.GetOutput().GetNumberOfPoints()}")
    csv = os.path.join(WORK, "snap.csv")
    r = ctl(srv, "snapshot", name, "--fields", "position,pressure", "--out", csv)
    rows = open(csv).read().splitlines()
    check(r.returncode == 0 and len(rows) == 5001 and "pressure" in rows[0], f"csv: {rows[:1]}")
    png = os.path.join(WORK, "snap.png")
    r = ctl(srv, "snapshot", name, "--format", "png", "--color-by", "pressure", "--out", png)
    from vtkmodules.vtkIOImage import vtkPNGReader
    ir = vtkPNGReader()
    ir.SetFileName(png)
    ir.Update()
    img = ir.GetOutput()
    dims = img.GetDimensions()
    sc = img.GetPointData().GetScalars()
    colours = {tuple(int(sc.GetComponent(i, c)) for c in range(3))
               for i in range(0, dims[0] * dims[1], 37)}
    check(r.returncode == 0 and dims[0] == 800 and dims[1] == 600 and len(colours) > 5,
          f"png: {r.returncode} {r.stderr} {dims} {len(colours)} colours")
    # --range: a fixed colour range; a range far above every pressure paints all fluid with the
    # map's low end (viridis(0) = 68, 1, 84).
    ranged = os.path.join(WORK, "ranged.png")
    r = ctl(srv, "snapshot", name, "--format", "png", "--color-by", "pressure", "--range",
            "1e9:2e9", "--out", ranged)
    ir.SetFileName(ranged)
    ir.Update()
    sc = ir.GetOutput().GetPointData().GetScalars()
    low = sum(1 for i in range(0, dims[0] * dims[1], 7)
              if tuple(int(sc.GetComponent(i, c)) for c in range(3)) == (68, 1, 84))
    check(r.returncode == 0 and low > 2000, f"png --range: {r.returncode} {r.stderr} {low}")
    r = ctl(srv, "snapshot", name, "--format", "png", "--range", "5:1", "--out", ranged)
    check(r.returncode == 2 and b"--range" in r.stderr, f"png --range 5:1: {r.returncode} {r.stderr}")
    r = subprocess.run([SPHCTL, "--server", srv.address, "snapshot", name, "--format", "raw"],
                       capture_output=True, timeout=60)
    check(r.returncode == 0 and r.stdout[:4] == b"SPHF", f"raw: {r.returncode} {r.stdout[:8]}")
    if len(r.stdout) >= 64:
        _, version, step, t, n, dim, mask = struct.unpack("<4sIqdqII", r.stdout[:40])
        check(version == 1 and n == 5000 and dim == 2 and mask == 1 << 1,
              f"raw header: {version} {n} {dim} {mask}")
    raw_file = os.path.join(WORK, "snap.raw")
    r = ctl(srv, "snapshot", name, "--format", "raw", "--out", raw_file)
    data = open(raw_file, "rb").read() if os.path.exists(raw_file) else b""
    check(r.returncode == 0 and r.stdout == raw_file.encode() + b"\n" and data[:4] == b"SPHF" and
          len(data) > 64,
          f"snapshot raw --out FILE writes FILE: {r.returncode} {len(r.stdout)} {len(data)}")

    r = ctl(srv, "reset", name, json_out=True)
    check(r.returncode == 0 and int(json_lines(r)[0]["diagnostics"].get("step", 0)) == 0, "reset")
    r = ctl(srv, "delete", name, json_out=True)
    check(r.returncode == 0, "delete")
    r = ctl(srv, "get", name)
    check(r.returncode == 3 and b"not found" in r.stderr, f"get deleted: {r.returncode} {r.stderr}")

    # Bad input and the documented exit codes.
    bad = os.path.join(WORK, "bad.json")
    open(bad, "w").write("{ not json")
    r = ctl(srv, "create", bad)
    check(r.returncode == 4 and f"{bad}:1:3: not valid JSON".encode() in r.stderr,
          f"bad json, with line and column: {r.returncode} {r.stderr}")
    open(bad, "w").write('{\n  "kernel": "KERNEL_CUBIC_SPLINE",\n  "gravity": {"x": 0 "y": 1}\n}\n')
    r = ctl(srv, "create", bad)
    check(r.returncode == 4 and f"{bad}:3:22: not valid JSON".encode() in r.stderr,
          f"bad json on line 3: {r.stderr}")
    bad_enum = os.path.join(WORK, "bad_enum.json")
    doc = json.load(open(scene))
    doc["kernel"] = "KERNEL_GAUSS"
    json.dump(doc, open(bad_enum, "w"), indent=2)
    r = ctl(srv, "create", bad_enum)
    check(r.returncode == 4 and b'invalid value "KERNEL_GAUSS"' in r.stderr and
          b"valid values: KERNEL_CUBIC_SPLINE, KERNEL_WENDLAND_C2, KERNEL_WENDLAND_C4" in r.stderr,
          f"bad enum lists the values: {r.stderr}")
    wrong = os.path.join(WORK, "wrong.json")
    doc = json.load(open(scene))
    doc["fluid"]["equation_of_state"]["tait"]["sound_speed"] = -5
    json.dump(doc, open(wrong, "w"))
    r = ctl(srv, "create", wrong)
    check(r.returncode == 4 and wrong.encode() in r.stderr and
          b"fluid.equation_of_state.tait.sound_speed: must be >= 0 and finite, got -5" in r.stderr,
          f"bad field: {r.returncode} {r.stderr}")
    # A scene file in the first layout is refused, naming a field the scene no longer has
    # (client/migrate_scene.py converts it).
    old = os.path.join(WORK, "old_layout.json")
    doc = json.load(open(scene))
    doc["fluid"] = {"rest_density": 1000, "eos": "EQUATION_OF_STATE_TAIT"}
    json.dump(doc, open(old, "w"))
    r = ctl(srv, "create", old)
    check(r.returncode == 4 and old.encode() in r.stderr and
          b"(fluid) eos: Cannot find field" in r.stderr,
          f"old-layout field: {r.returncode} {r.stderr}")
    r = ctl(srv, "create", os.path.join(WORK, "missing.json"))
    check(r.returncode == 3 and b"missing.json: cannot read the scene file: No such file or directory"
          in r.stderr, f"missing file: {r.returncode} {r.stderr}")
    r = ctl(srv, "create", WORK)
    check(r.returncode == 3 and b"Is a directory" in r.stderr, f"a folder as scene: {r.stderr}")
    r = ctl(srv, "step", "sessions/abc", "--stepz", "3")
    check(r.returncode == 2 and b"--stepz" in r.stderr, f"bad flag: {r.returncode} {r.stderr}")
    r = ctl(srv, "frobnicate")
    check(r.returncode == 2, "unknown command")
    r = ctl(None, "--timeout", "2", "list")
    check(r.returncode == 6 and b"cannot reach sphd at 127.0.0.1:1 (Connection refused)" in r.stderr
          and b"--server HOST:PORT" in r.stderr and b"failed to connect" not in r.stderr,
          f"unreachable server: {r.returncode} {r.stderr}")
    r = subprocess.run([SPHCTL, "--server", "nosuchhost.invalid:50051", "health"],
                       capture_output=True, timeout=60)
    check(r.returncode == 6 and b"cannot resolve the host of nosuchhost.invalid:50051" in r.stderr
          and b"C-ares" not in r.stderr, f"unresolvable host: {r.returncode} {r.stderr}")
    r = ctl(srv, "run", scene, "--until", "0.01", "--every", "0.005", "--format", "bmp")
    check(r.returncode == 2 and b"--format" in r.stderr, "bad format")
    diverging = os.path.join(WORK, "diverging.json")
    doc = json.load(open(scene))
    doc["time_step"] = {"fixed": {"dt": 0.01}}
    json.dump(doc, open(diverging, "w"))
    r = ctl(srv, "run", diverging, "--until", "1", "--every", "0.1", "--out",
            os.path.join(WORK, "div"))
    check(r.returncode == 5 and b"diverged" in r.stderr, f"diverged: {r.returncode} {r.stderr}")
    # run --probes: every sample of the run as CSV, fetched before the session is deleted.
    run_csv = os.path.join(WORK, "run-probes.csv")
    r = ctl(srv, "run", scene, "--until", "0.005", "--every", "0.0025", "--out",
            os.path.join(WORK, "run-probes"), "--probes", run_csv)
    rows = [l.split(",") for l in open(run_csv).read().splitlines()] if r.returncode == 0 else []
    check(rows and rows[0] == ["step", "time"] + probe_names and len(rows) > 3,
          f"run --probes: {r.returncode} {r.stderr} {rows[:2]}")
    steps = [int(x[0]) for x in rows[1:]]
    times = [float(x[1]) for x in rows[1:]]
    check(steps == list(range(0, 10 * len(steps), 10)) and times == sorted(times) and
          times[0] == 0 and times[-1] <= 0.005 + 1e-12, f"run --probes rows: {steps} {times}")
    check(all(float(x[5]) >= 0 for x in rows[1:]), "run --probes: kinetic energy >= 0")

    # run: position, velocity, density and pressure unless --fields; positions added for vtp.
    out = os.path.join(WORK, "run-default")
    r = ctl(srv, "run", scene, "--until", "0.004", "--every", "0.002", "--out", out)
    n, arrays = vtp_arrays(os.path.join(out, "frame_000001.vtp")) if r.returncode == 0 else (0, set())
    check(n == 5000 and arrays == {"velocity", "density", "pressure"},
          f"run's default fields: {r.returncode} {r.stderr} {arrays}")
    # Its summary on stderr: steps and stepping time.
    check(re.search(rb"sessions/\S+: \d+ steps to t = 0.004 s in [0-9.]+ s of stepping", r.stderr),
          f"run reports steps and stepping time: {r.stderr}")
    out = os.path.join(WORK, "run-density")
    r = ctl(srv, "run", scene, "--until", "0.004", "--every", "0.002", "--out", out,
            "--fields", "density")
    n, arrays = vtp_arrays(os.path.join(out, "frame_000001.vtp")) if r.returncode == 0 else (0, set())
    check(n == 5000 and arrays == {"density"}, f"run --fields density: {r.returncode} {r.stderr}")
    # run --json: the frames, then a summary with the session, steps and stepping time.
    r = ctl(srv, "run", scene, "--until", "0.004", "--every", "0.002", "--out", out, "--keep",
            json_out=True)
    lines = json_lines(r)
    last = lines[-1] if lines else {}
    check(r.returncode == 0 and len(lines) == 4 and last.get("kept") is True and
          last.get("session", "").startswith("sessions/") and last.get("steps", 0) > 0 and
          last.get("step_wall_seconds", 0) > 0 and last.get("frames") == 3,
          f"run --json --keep summary: {r.returncode} {last} {r.stderr}")
    if last.get("session"):
        kept = json_lines(ctl(srv, "get", last["session"], json_out=True))[0]
        check(kept["diagnostics"]["step"] == last["steps"], f"the kept session: {kept['diagnostics']}")
        ctl(srv, "delete", last["session"])
    # Ctrl-C: the session run created is deleted (kept with --keep), said on stderr, exit 130.
    before = [x["name"] for x in json_lines(ctl(srv, "list", json_out=True))]
    rc, err, lines = interrupt_run(srv, scene)
    gone = re.search(r"interrupted; deleted (sessions/[\w.-]+)", err)
    check(rc == 130 and gone and lines and lines[-1].get("interrupted") is True,
          f"Ctrl-C in run: {rc} {err} {lines[-1:]}")
    check([x["name"] for x in json_lines(ctl(srv, "list", json_out=True))] == before,
          "Ctrl-C leaves no session behind")
    rc, err, lines = interrupt_run(srv, scene, "--keep")
    kept = re.search(r"interrupted; kept (sessions/[\w.-]+)", err)
    names = [x["name"] for x in json_lines(ctl(srv, "list", json_out=True))]
    check(rc == 130 and kept and sorted(names) == sorted(before + [kept.group(1)]),
          f"Ctrl-C in run --keep: {rc} {err} {names}")
    if kept:
        ctl(srv, "delete", kept.group(1))
    check(srv.stop() == 0, "sphd exits 0 on SIGTERM")

    # Authentication.
    token_file = os.path.join(WORK, "token")
    open(token_file, "w").write("t0ken\n")
    auth = Server("--auth_token_file", token_file)
    r = ctl(auth, "list")
    check(r.returncode == 7, f"no token: {r.returncode}")
    r = ctl(auth, "--token", "nope", "list")
    check(r.returncode == 7, "wrong token")
    r = subprocess.run([SPHCTL, "--server", auth.address, "--token-file", token_file, "list"],
                       capture_output=True, timeout=30)
    check(r.returncode == 0, f"token file: {r.returncode} {r.stderr}")
    r = ctl(auth, "health")
    check(r.returncode == 0, "health needs no token")
    auth.stop()

    # `run` of every example scene, briefly.
    srv = Server("--threads_per_session", "2")
    short = {"elliptical_drop.json": ("0.0004", "0.0002"), "lecture_demo.json": ("0.004", "0.002")}
    for f in sorted(os.listdir(SCENES)):
        if not f.endswith(".json"):
            continue
        until, every = short.get(f, ("0.002", "0.001"))
        out = os.path.join(WORK, "run-" + f[:-5])
        r = ctl(srv, "run", os.path.join(SCENES, f), "--until", until, "--every", every,
                "--format", "vtp", "--fields", "position,velocity", "--out", out, json_out=True)
        lines = json_lines(r) if r.returncode == 0 else []
        check(r.returncode == 0 and len(lines) == 4 and "session" in lines[-1] and
              os.path.exists(os.path.join(out, "frames.pvd")),
              f"run {f}: {r.returncode} {r.stderr.decode()[-300:]}")
    r = ctl(srv, "list", json_out=True)
    check(json_lines(r) == [], "run deletes its sessions")
    srv.stop()

    print(f"sphctl: {passed} passed, {len(failures)} failed")
    shutil.rmtree(WORK, ignore_errors=True)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
