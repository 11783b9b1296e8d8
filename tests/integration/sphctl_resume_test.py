#!/usr/bin/python3
"""sphctl stream and run --resume against the real sphd with --state_dir.

A stream is cut by kill -9 of the server (and a run by a SIGTERM) in the middle; the server is
started again on the same state directory and address; sphctl waits for it, finds the session at
its last checkpoint and streams on. The frames it leaves are, file for file and byte for byte,
those of the same stream on a server that never stopped: time-based frames (--every, landing on
the uninterrupted stream's frame times) and step-based ones (--every-steps), VTK with its .pvd
collection. Without a state directory the restarted server has no session, and sphctl says so.
`sphctl save` writes a session to the state directory at once (a kill -9 afterwards keeps that
step), and says why not where there is none.

usage: sphctl_resume_test.py SPHD SPHCTL SCENES_DIR
"""
import filecmp
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

SPHD, SPHCTL, SCENES = sys.argv[1:4]
WORK = tempfile.mkdtemp(prefix="sphctl-resume-test-")
failures = []
passed = 0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print("FAIL:", what, file=sys.stderr)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, port, *args):
        self.address = f"127.0.0.1:{port}"
        self.port_file = os.path.join(WORK, f"port-{time.time_ns()}")
        self.log_path = os.path.join(WORK, f"sphd-{time.time_ns()}.log")
        self.proc = subprocess.Popen([SPHD, "--listen", self.address, "--port_file",
                                      self.port_file, *args], stdout=open(self.log_path, "w"),
                                     stderr=subprocess.STDOUT)
        for _ in range(2000):
            if os.path.exists(self.port_file) or self.proc.poll() is not None:
                break
            time.sleep(0.01)
        check(os.path.exists(self.port_file), f"sphd started: {self.log()}")

    def log(self):
        return open(self.log_path).read()

    def stop(self, sig=signal.SIGTERM):
        self.proc.send_signal(sig)
        return self.proc.wait(timeout=30)


def ctl(address, *args):
    return subprocess.run([SPHCTL, "--server", address, *args], capture_output=True, timeout=300)


def frames_in(d):
    return sorted(f for f in os.listdir(d)) if os.path.isdir(d) else []


def wait_for_frames(d, n, proc):
    for _ in range(3000):
        if len([f for f in frames_in(d) if f.startswith("frame_")]) >= n or proc.poll() is not None:
            return
        time.sleep(0.01)


def same_dirs(a, b, what):
    fa, fb = frames_in(a), frames_in(b)
    check(fa == fb and len(fa) > 3, f"{what}: the same files ({len(fa)} vs {len(fb)}): {fa} {fb}")
    differ = [f for f in fa if f in fb and not filecmp.cmp(os.path.join(a, f), os.path.join(b, f),
                                                             shallow=False)]
    check(not differ, f"{what}: files that differ: {differ}")


scene = os.path.join(SCENES, "dam_break_2d.json")
flags = ["--fields", "position,velocity,density", "--format", "vtp"]


def straight(every_flag, every, until, out):
    """The same stream on a server that never stopped."""
    srv = Server(free_port())
    name = ctl(srv.address, "create", scene).stdout.decode().strip()
    r = ctl(srv.address, "stream", name, every_flag, every, "--until", until, "--out", out, *flags)
    check(r.returncode == 0, f"straight stream: {r.returncode} {r.stderr}")
    srv.stop()


def interrupted(every_flag, every, until, out, sig, state_args):
    """The stream with --resume, its server killed by `sig` after some frames and started again."""
    port = free_port()
    state = os.path.join(WORK, f"state-{time.time_ns()}")
    srv = Server(port, "--state_dir", state, *state_args)
    name = ctl(srv.address, "create", scene).stdout.decode().strip()
    p = subprocess.Popen([SPHCTL, "--server", srv.address, "stream", name, every_flag, every,
                          "--until", until, "--out", out, "--resume", "--resume-timeout", "60",
                          *flags], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    wait_for_frames(out, 6, p)
    check(p.poll() is None, "the stream was still running when the server went away")
    srv.stop(sig)
    time.sleep(0.3)
    again = Server(port, "--state_dir", state)
    out_, err = p.communicate(timeout=240)
    err = err.decode()
    check(p.returncode == 0, f"resumed stream: exit {p.returncode}: {err}")
    check("waiting up to 60 s for it (--resume)" in err and "resuming at frame" in err,
          f"sphctl says it resumes: {err}")
    print(err.strip().splitlines()[-1] if err.strip() else "(no stderr)")
    again.stop()
    return err


# Time-based frames, the server killed with SIGKILL; checkpoints every 7 steps (so the session
# comes back between two frame times, behind the last frame written).
a, b = os.path.join(WORK, "straight-time"), os.path.join(WORK, "resumed-time")
straight("--every", "0.002", "0.05", a)
interrupted("--every", "0.002", "0.05", b, signal.SIGKILL,
            ["--checkpoint_every", "0", "--checkpoint_every_steps", "7"])
same_dirs(a, b, "--every, kill -9")

# Step-based frames, the server stopped with SIGTERM (written at its last step, past the last
# frame).
a, b = os.path.join(WORK, "straight-steps"), os.path.join(WORK, "resumed-steps")
straight("--every-steps", "9", "0.05", a)
interrupted("--every-steps", "9", "0.05", b, signal.SIGTERM, [])
same_dirs(a, b, "--every-steps, SIGTERM")

# Without a state directory the session is gone: said so, exit 3.
port = free_port()
srv = Server(port)
name = ctl(srv.address, "create", scene).stdout.decode().strip()
out = os.path.join(WORK, "gone")
p = subprocess.Popen([SPHCTL, "--server", srv.address, "stream", name, "--every", "0.002",
                      "--until", "0.5", "--out", out, "--resume", *flags],
                     stdout=subprocess.PIPE, stderr=subprocess.PIPE)
wait_for_frames(out, 2, p)
srv.stop(signal.SIGKILL)
again = Server(port)
_, err = p.communicate(timeout=120)
check(p.returncode == 3 and b"the server is back without the session" in err,
      f"no state dir: exit {p.returncode}: {err}")
again.stop()

# sphctl save: the session on disk now, with no interval due; a kill -9 then keeps that step.
port = free_port()
state = os.path.join(WORK, "state-save")
srv = Server(port, "--state_dir", state, "--checkpoint_every", "300")
name = ctl(srv.address, "create", scene).stdout.decode().strip()
ctl(srv.address, "step", name, "--steps", "12")
r = ctl(srv.address, "save", name)
out = r.stdout.decode()
check(r.returncode == 0 and out.startswith(f"{name}: step 12 (t = ") and "written in" in out
      and ".ckpt, " in out, f"sphctl save: exit {r.returncode}: {out} {r.stderr}")
r = ctl(srv.address, "--json", "save", name.split("/")[1])  # a bare id works too
j = json.loads(r.stdout.decode()) if r.returncode == 0 else {}
check(j.get("name") == name and j.get("step") == 12 and j.get("written") is False
      and j.get("bytes") == os.path.getsize(j.get("path", "/nonexistent"))
      and isinstance(j.get("bytes"), int), f"sphctl --json save, again: {r.stdout} {r.stderr}")
ctl(srv.address, "step", name, "--steps", "5")
srv.stop(signal.SIGKILL)
again = Server(port, "--state_dir", state)
got = json.loads(ctl(again.address, "--json", "get", name).stdout.decode() or "{}")
check(got.get("diagnostics", {}).get("step") == 12,
      f"after kill -9 the session is back at the step saved: {got.get('diagnostics')}")
r = ctl(again.address, "save", "sessions/nope")
check(r.returncode == 3 and b"not found" in r.stderr, f"save of no session: {r.returncode} {r.stderr}")
again.stop()
srv = Server(free_port())
name = ctl(srv.address, "create", scene).stdout.decode().strip()
r = ctl(srv.address, "save", name)
check(r.returncode == 1 and b"not saved: SaveSession: this server keeps no state directory"
      in r.stderr, f"save without --state_dir: exit {r.returncode}: {r.stderr}")
srv.stop()

shutil.rmtree(WORK, ignore_errors=True)
print(f"{passed} checks passed, {len(failures)} failed")
sys.exit(1 if failures else 0)
