#!/usr/bin/python3
"""The container and deployment files against the real sphd and sphctl.

    check_deploy_yaml.py SPHD SPHCTL REPO_ROOT

1. Static: deploy/Dockerfile, deploy/docker-compose.yml and deploy/k8s/*.yaml parse, and what
   they name exists: every sphd flag is in `sphd --help`, every sphctl flag and command in
   `sphctl --help`; the port is the same in the Dockerfile's EXPOSE, its --listen, the compose
   ports, the k8s containerPort and Services; the secret files sphd and sphctl are given are the
   files the compose secrets / k8s Secret volumes mount; the health checks and probes ask the
   gRPC health service (sphctl health) on that port, with the CA when sphd serves TLS; the stop
   grace is longer than sphd's --shutdown_grace; the k8s security context matches the image's
   user; --core_budget equals the CPU limit; with --state_dir a startupProbe whose window
   (periodSeconds x failureThreshold) covers restoring --max_total_particles' sessions.
2. Live: for each place that runs sphd, the real sphd starts with its flags and its secret files
   (made by deploy/dev_secrets.sh, at temporary paths), every probe command answers SERVING,
   sphctl with the mounted token and CA reaches the API, a call without the token is refused,
   and SIGTERM ends sphd with exit 0 inside the stop grace.
3. Self-test: broken copies of the files (a wrong port, a misspelt flag, a probe without the CA,
   a grace shorter than the server's, ...) each make the static checks fail.
"""
import copy
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import deploy_config as dc  # noqa: E402

SECRET_FLAGS = ("--auth_token_file", "--tls_cert_file", "--tls_key_file")
SPHCTL_DEFAULT_SERVER = "127.0.0.1:50051"


def sphd_help(sphd):
    """{flag name: default string} from abseil's `sphd --help`."""
    out = subprocess.run([sphd, "--help"], capture_output=True, text=True, timeout=30)
    text = out.stdout + out.stderr
    flags = {}
    for m in re.finditer(r"^\s+--(\w+) \((.*?)\);\s+default: (.*?);$", text, re.M | re.S):
        flags["--" + m.group(1)] = m.group(3).strip().strip('"')
    if "--listen" not in flags:
        sys.exit(f"cannot read sphd --help:\n{text[:2000]}")
    return flags


def sphctl_help(sphctl):
    """(flags, commands) from `sphctl --help`."""
    text = subprocess.run([sphctl, "--help"], capture_output=True, text=True, timeout=30).stdout
    flags = set(re.findall(r"^\s+(--[\w-]+|-\w)\b", text, re.M))
    flags |= set(re.findall(r"(?<![\w-])(--[a-z][\w-]*)", text))
    commands = set()
    section = None
    for line in text.splitlines():
        if re.match(r"^\S.*:$", line):
            section = line[:-1]
        elif section == "commands" and re.match(r"^  [a-z]", line):
            commands.add(line.split()[0])
    if "--server" not in flags or "health" not in commands:
        sys.exit(f"cannot read sphctl --help:\n{text[:2000]}")
    return flags, commands


def port_of(address):
    return int(address.rsplit(":", 1)[1])


def sphctl_positionals(argv, flags):
    """The non-flag words of an sphctl argv (after the program), skipping flag values."""
    valued = {"--server", "--token", "--token-file", "--tls-ca", "--timeout", "--fields",
              "--format", "--out", "--encoding", "--color-by", "--size", "--every",
              "--every-steps", "--until", "--frames", "--since", "--csv", "--probes", "--steps"}
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a.startswith("-"):
            if a in valued:
                i += 1
        else:
            out.append(a)
        i += 1
    return out


class Checker:
    def __init__(self, sphd_flags, sphctl_flags, sphctl_commands):
        self.sphd_flags = sphd_flags
        self.sphctl_flags = sphctl_flags
        self.sphctl_commands = sphctl_commands

    # ---- the image ----
    def image(self, d, problems):
        df = d["dockerfile"]
        bad = lambda m: problems.append("Dockerfile: " + m)
        if len(df.stages) < 2:
            bad("not multi-stage")
        for s in df.stages:
            if s["from"] != "docker.io/library/debian:bookworm-slim":
                bad(f"FROM {s['from']}: want docker.io/library/debian:bookworm-slim")
        with open(os.path.join(d["root"], ".ci/run")) as f:
            ci = f.read()
        build = df.stages[0]
        build_runs = " ".join(df.all("RUN", build))
        if "deploy/install_deps.sh build" not in build_runs:
            bad("the build stage does not run deploy/install_deps.sh build")
        for cmd in ("cmake -S . -B build -DCMAKE_BUILD_TYPE=Release", "cmake --build build -j2"):
            if cmd not in ci:
                bad(f"'{cmd}' is no longer CI's command (.ci/run); update the Dockerfile")
            elif cmd not in build_runs:
                bad(f"the build stage does not run CI's '{cmd}'")
        if "install_deps.sh runtime" not in " ".join(df.all("RUN", df.final)):
            bad("the runtime stage does not install with install_deps.sh runtime")
        copies = " ".join(df.all("COPY", df.final))
        for b in ("sphd", "sphctl"):
            if not re.search(rf"--from=\S+ .*/bin/{b}\b.* /usr/local/bin/", copies):
                bad(f"{b} is not copied from the build stage into /usr/local/bin/")
        user = df.last("USER") or ""
        uid = user.split(":")[0]
        if not uid.isdigit() or int(uid) == 0:
            bad(f"USER {user!r}: want a numeric non-root uid")
        expose = (df.last("EXPOSE") or "").split()
        if len(expose) != 1:
            bad(f"EXPOSE {expose}: want exactly one port")
            return
        port = int(expose[0].split("/")[0])
        d["port"] = port
        d["uid"] = int(uid) if uid.isdigit() else None
        ep = df.exec_form(df.last("ENTRYPOINT") or "")
        if not ep or not ep[0].endswith("/sphd"):
            bad(f"ENTRYPOINT {df.last('ENTRYPOINT')}: want exec form starting with sphd")
            return
        d["entrypoint"] = ep
        self.sphd_args("ENTRYPOINT", ep[1:], problems)
        listen = dc.flag_value(ep, "--listen") or self.sphd_flags["--listen"]
        if listen != f"0.0.0.0:{port}":
            bad(f"sphd listens on {listen}, want 0.0.0.0:{port} (EXPOSE)")
        sig = df.last("STOPSIGNAL")
        if sig not in (None, "SIGTERM", "15"):
            bad(f"STOPSIGNAL {sig}: sphd shuts down gracefully on SIGTERM")
        opts, hc = df.healthcheck()
        if hc is None:
            bad("no exec-form HEALTHCHECK CMD")
        else:
            self.probe("Dockerfile HEALTHCHECK", hc, port, tls_ca_paths=None, problems=problems)

    def sphd_args(self, where, args, problems):
        for name in dc.flag_names(args):
            if name not in self.sphd_flags:
                problems.append(f"{where}: sphd has no flag {name} (sphd --help)")

    # ---- a health check / probe ----
    def probe(self, where, argv, port, tls_ca_paths, problems):
        """tls_ca_paths: None when sphd serves plaintext, else the mounted secret paths."""
        bad = lambda m: problems.append(f"{where}: {m}")
        if argv[:1] == ["grpc"]:
            if str(port) != argv[1] and argv[1] != "grpc":
                bad(f"grpc probe on port {argv[1]}, sphd listens on {port}")
            if tls_ca_paths is not None:
                bad("the kubelet's grpc probe speaks plaintext, sphd serves TLS")
            return
        if not argv or argv[0] != "/usr/local/bin/sphctl":
            bad(f"{argv[:1]}: want /usr/local/bin/sphctl (where the image puts it)")
            return
        for name in dc.flag_names(argv[1:]):
            if name not in self.sphctl_flags:
                bad(f"sphctl has no flag {name}")
        words = sphctl_positionals(argv[1:], self.sphctl_flags)
        if words != ["health"]:
            bad(f"runs sphctl {words}, want the health command (the gRPC health service)")
        server = dc.flag_value(argv, "--server") or SPHCTL_DEFAULT_SERVER
        if port_of(server) != port:
            bad(f"checks {server}, sphd listens on port {port}")
        ca = dc.flag_value(argv, "--tls-ca")
        if tls_ca_paths is None and ca:
            bad("passes --tls-ca to a plaintext server")
        if tls_ca_paths is not None:
            if not ca:
                bad("sphd serves TLS but the check has no --tls-ca")
            elif ca not in tls_ca_paths:
                bad(f"--tls-ca {ca} is not a mounted secret ({sorted(tls_ca_paths)})")

    # ---- one place that runs sphd ----
    def target(self, d, t, problems):
        bad = lambda m: problems.append(f"{t.name}: {m}")
        port = d.get("port")
        self.sphd_args(t.name, t.args, problems)
        listen = dc.flag_value(t.args, "--listen")
        if listen and listen != f"0.0.0.0:{port}":
            bad(f"--listen {listen}: the image's port is {port}")
        if t.container_port != port:
            bad(f"exposes port {t.container_port}, sphd listens on {port} (Dockerfile EXPOSE)")
        for flag in SECRET_FLAGS:
            v = dc.flag_value(t.args, flag)
            if v is None:
                continue
            if v not in t.secret_files:
                bad(f"{flag}={v} is not a mounted secret file ({sorted(t.secret_files)})")
            elif t.secret_files[v] is None:
                bad(f"{flag}={v}: its secret key has no source in the documented commands")
        if not dc.flag_value(t.args, "--auth_token_file"):
            bad("no --auth_token_file: the token comes from a secret file")
        tls = [dc.flag_value(t.args, f) for f in ("--tls_cert_file", "--tls_key_file")]
        if any(tls) and not all(tls):
            bad("--tls_cert_file and --tls_key_file go together")
        ca_paths = set(t.secret_files) if all(tls) else None
        if not t.probes:
            bad("no health check")
        for name, argv in t.probes.items():
            self.probe(f"{t.name} {name}", argv, port, ca_paths, problems)
        # Sessions kept on a volume that outlives the container (the root file system is
        # read-only, and a restarted container starts from the image).
        state = dc.flag_value((d.get("entrypoint") or [])[1:] + t.args, "--state_dir")
        if not state:
            bad("no --state_dir: its sessions would not survive a restart")
        else:
            under = [p for p in t.writable_mounts if state == p or state.startswith(p.rstrip("/") + "/")]
            kind = t.writable_mounts[max(under, key=len)] if under else None
            if not kind or not kind.startswith(("named volume", "claim")):
                bad(f"--state_dir={state} is not on a persistent volume (mounted there: {kind})")
        grace = float(dc.flag_value(t.args, "--shutdown_grace") or self.sphd_flags["--shutdown_grace"])
        if t.stop_grace is None or t.stop_grace <= grace + 1:
            bad(f"stop grace {t.stop_grace} s is not longer than --shutdown_grace {grace} s + 1 s")

    # ---- compose ----
    def compose(self, d, problems):
        c = d["compose"]
        bad = lambda m: problems.append("compose: " + m)
        svcs = c.get("services", {})
        if "sphd" not in svcs:
            bad("no sphd service")
            return
        t = dc.compose_target(d)
        self.target(d, t, problems)
        if "healthcheck" not in t.probes:
            bad("sphd has no healthcheck")
        top = c.get("secrets") or {}
        with open(os.path.join(d["root"], "deploy/dev_secrets.sh")) as f:
            made = set(re.findall(r"\$dir/(\w+)", f.read()))
        for name, s in top.items():
            f = (s or {}).get("file", "")
            if not f.startswith("./secrets/") or os.path.basename(f) not in made:
                bad(f"secret {name}: file {f} is not one deploy/dev_secrets.sh writes")
        jobs = [n for n in svcs if n != "sphd"]
        if not jobs:
            bad("no one-shot sphctl job")
        for n in jobs:
            self.compose_job(d, n, t, problems)

    def compose_job(self, d, n, server, problems):
        svc = d["compose"]["services"][n]
        bad = lambda m: problems.append(f"compose:{n}: {m}")
        ep = svc.get("entrypoint") or []
        if ep != ["/usr/local/bin/sphctl"]:
            bad(f"entrypoint {ep}: want [/usr/local/bin/sphctl]")
        argv = list(svc.get("command") or [])
        for name in dc.flag_names(argv):
            if name not in self.sphctl_flags:
                bad(f"sphctl has no flag {name}")
        words = sphctl_positionals(argv, self.sphctl_flags)
        if not words or words[0] != "run":
            bad(f"runs sphctl {words[:1]}, want run")
            return
        if words[0] not in self.sphctl_commands:
            bad(f"sphctl has no command {words[0]}")
        scene = words[1] if len(words) > 1 else ""
        m = re.fullmatch(r"/usr/local/share/sphd/scenes/(\w+\.json)", scene)
        copies = " ".join(d["dockerfile"].all("COPY", d["dockerfile"].final))
        if not m or not os.path.exists(os.path.join(d["root"], "scenes", m.group(1))):
            bad(f"scene {scene} is not one of scenes/*.json in the image")
        elif not re.search(r"(^| )scenes/\*\.json /usr/local/share/sphd/scenes/", copies):
            bad("the image does not carry scenes/ in /usr/local/share/sphd/scenes/")
        addr = dc.flag_value(argv, "--server") or SPHCTL_DEFAULT_SERVER
        if addr != f"sphd:{d.get('port')}":
            bad(f"--server {addr}: want sphd:{d.get('port')} (the service and its port)")
        dep = (svc.get("depends_on") or {}).get("sphd") if isinstance(svc.get("depends_on"), dict) else None
        if not dep or dep.get("condition") != "service_healthy":
            bad("does not wait for sphd to be healthy (depends_on condition: service_healthy)")
        mine = {"/run/secrets/" + (s if isinstance(s, str) else s.get("target", s["source"]))
                for s in svc.get("secrets") or []}
        if dc.flag_value(server.args, "--auth_token_file"):
            tf = dc.flag_value(argv, "--token-file")
            if not tf or tf not in mine:
                bad(f"sphd requires a token; --token-file {tf} is not a mounted secret")
        if dc.flag_value(server.args, "--tls_cert_file"):
            ca = dc.flag_value(argv, "--tls-ca")
            if not ca or ca not in mine:
                bad(f"sphd serves TLS; --tls-ca {ca} is not a mounted secret")
        out = dc.flag_value(argv, "--out") or "frames"
        targets = [str(v).split(":")[1] for v in svc.get("volumes") or [] if ":" in str(v)]
        if out not in targets:
            bad(f"--out {out} is not a mounted folder ({targets})")

    # ---- kubernetes ----
    def k8s(self, d, problems):
        workloads = dc.k8s_workloads(d)
        kinds = {w["kind"] for _, w in workloads}
        for k in ("Deployment", "StatefulSet"):
            if k not in kinds:
                problems.append(f"k8s: no {k}")
        pods = []
        for fn, w in workloads:
            t = dc.k8s_target(d, fn, w)
            self.target(d, t, problems)
            self.k8s_workload(d, t, w, problems)
            pods.append((fn, w))
        services = [(fn, s) for fn, docs in d["k8s"].items() for s in docs if s.get("kind") == "Service"]
        if not services:
            problems.append("k8s: no Service")
        for fn, s in services:
            self.k8s_service(d, fn, s, pods, problems)
        for fn, w in pods:
            if w["kind"] == "StatefulSet":
                hs = [s for f, s in services if s["metadata"]["name"] == w["spec"].get("serviceName")]
                if not hs or hs[0]["spec"].get("clusterIP") != "None":
                    problems.append(f"k8s:{fn}: serviceName {w['spec'].get('serviceName')} is not "
                                    "a headless Service (clusterIP: None): no address per replica")
        containers = [w["spec"]["template"]["spec"]["containers"] for _, w in pods]
        if any(c != containers[0] for c in containers):
            problems.append("k8s: the Deployment's and the StatefulSet's containers differ")

    def k8s_workload(self, d, t, w, problems):
        bad = lambda m: problems.append(f"{t.name}: {m}")
        spec = w["spec"]["template"]["spec"]
        c = spec["containers"][0]
        labels = w["spec"]["template"]["metadata"].get("labels", {})
        sel = w["spec"].get("selector", {}).get("matchLabels", {})
        if not sel or any(labels.get(k) != v for k, v in sel.items()):
            bad("selector does not match the pod labels")
        if w["kind"] == "Deployment" and w["spec"].get("replicas", 1) != 1:
            bad("a Deployment behind one Service must have one replica: sessions live in one pod")
        for p in ("readinessProbe", "livenessProbe"):
            if p not in t.probes:
                bad(f"no {p}")
        # sphd restores its state directory before it listens: a startup probe must hold off
        # the liveness probe for as long as restoring what the limits allow can take.
        if dc.flag_value(t.args, "--state_dir"):
            sp = c.get("startupProbe")
            if not sp:
                bad("no startupProbe: with --state_dir sphd restores its sessions before it "
                    "listens, and the liveness probe would kill it meanwhile")
            else:
                particles = int(dc.flag_value(t.args, "--max_total_particles") or 8_000_000)
                need = STARTUP_SECONDS_PER_MILLION * particles / 1e6
                window = sp.get("periodSeconds", 10) * sp.get("failureThreshold", 3)
                if window < need:
                    bad(f"startupProbe allows {window:g} s (periodSeconds x failureThreshold), "
                        f"restoring {particles} particles may take {need:g} s "
                        f"({STARTUP_SECONDS_PER_MILLION} s per million)")
        res = c.get("resources", {})
        for k in ("requests", "limits"):
            for r in ("cpu", "memory"):
                if r not in res.get(k, {}):
                    bad(f"no resources.{k}.{r}")
        cpu = str(res.get("limits", {}).get("cpu", ""))
        budget = dc.flag_value(t.args, "--core_budget")
        if not cpu.isdigit() or budget != cpu:
            bad(f"--core_budget {budget} differs from the CPU limit {cpu!r} "
                "(sphd counts the node's cores, not the limit)")
        psc, csc = spec.get("securityContext", {}), c.get("securityContext", {})
        if not psc.get("runAsNonRoot"):
            bad("securityContext.runAsNonRoot is not set")
        if psc.get("runAsUser", d.get("uid")) != d.get("uid"):
            bad(f"runAsUser {psc.get('runAsUser')} is not the image's user {d.get('uid')}")
        if csc.get("allowPrivilegeEscalation") is not False:
            bad("allowPrivilegeEscalation is not false")
        if csc.get("readOnlyRootFilesystem") is not True:
            bad("readOnlyRootFilesystem is not true")
        if "ALL" not in (csc.get("capabilities", {}).get("drop") or []):
            bad("capabilities are not all dropped")

    def k8s_service(self, d, fn, s, pods, problems):
        bad = lambda m: problems.append(f"k8s:{fn}:Service/{s['metadata']['name']}: {m}")
        sel = s["spec"].get("selector", {})
        matched = [w for _, w in pods
                   if all(w["spec"]["template"]["metadata"]["labels"].get(k) == v for k, v in sel.items())]
        if not sel or len(matched) != 1:
            bad(f"selects {len(matched)} workloads, want exactly one")
        for p in s["spec"].get("ports", []):
            if p.get("targetPort") not in ("grpc", d.get("port")):
                bad(f"targetPort {p.get('targetPort')}: want grpc or {d.get('port')}")
            if p.get("port") != d.get("port"):
                bad(f"port {p.get('port')}: clients and sphctl expect {d.get('port')}")

    def all(self, d):
        problems = []
        self.image(d, problems)
        if "port" in d:
            self.compose(d, problems)
            self.k8s(d, problems)
        return problems


# ---- live: the real sphd with each target's flags and secret files ----
def live(d, sphd, sphctl, sphd_flags):
    problems = []
    with tempfile.TemporaryDirectory() as tmp:
        secrets = os.path.join(tmp, "secrets")
        subprocess.run(["bash", os.path.join(d["root"], "deploy/dev_secrets.sh"), secrets],
                       check=True, capture_output=True)
        for t in dc.targets(d):
            problems += live_target(t, tmp, secrets, sphd, sphctl, sphd_flags, d["port"])
    return problems


def live_target(t, tmp, secrets, sphd, sphctl, sphd_flags, port):
    bad = []
    remap = lambda a: a
    if t.secret_files:
        pairs = sorted(t.secret_files.items(), key=lambda kv: -len(kv[0]))
        def remap(a):  # container path -> the same file under tmp
            for path, f in pairs:
                if a.endswith(path):
                    return a[: -len(path)] + os.path.join(secrets, f or "missing")
            return a
    port_file = os.path.join(tmp, "port")
    if os.path.exists(port_file):
        os.remove(port_file)
    # The state directory: one of the test's own, not the container's path on this machine.
    state = os.path.join(tmp, "state-" + re.sub(r"[^A-Za-z0-9]+", "-", t.name))
    args = [remap(a) for a in t.args if not a.startswith("--state_dir")]
    args += ["--state_dir=" + state, "--listen=127.0.0.1:0", "--port_file=" + port_file,
             "--log_level=warn"]
    proc = subprocess.Popen([sphd] + args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        for _ in range(200):
            if os.path.exists(port_file) or proc.poll() is not None:
                break
            time.sleep(0.05)
        if not os.path.exists(port_file):
            out = proc.communicate(timeout=10)[0] if proc.poll() is not None else ""
            return [f"{t.name}: sphd did not start with {shlex.join(args)}: {out.strip()}"]
        with open(port_file) as f:
            bound = int(f.read())

        def run(argv):
            argv = [remap(a).replace(f":{port}", f":{bound}") for a in argv]
            argv = [sphctl if a == "/usr/local/bin/sphctl" else a for a in argv]
            r = subprocess.run(argv, capture_output=True, text=True, timeout=30)
            return r, argv

        for name, argv in t.probes.items():
            if argv[:1] == ["grpc"]:
                argv = ["/usr/local/bin/sphctl", "--server", f"127.0.0.1:{port}", "health"]
            r, real = run(argv)
            if r.returncode != 0 or "SERVING" not in r.stdout:
                bad.append(f"{t.name} {name}: {shlex.join(real)} -> exit {r.returncode}: "
                           f"{r.stdout.strip()} {r.stderr.strip()}")
        # The API with the mounted token and CA, and without the token.
        base = ["/usr/local/bin/sphctl", "--server", f"localhost:{port}", "--timeout", "10"]
        ca = dc.flag_value(t.args, "--tls_cert_file")
        if ca:
            cas = [p for p, f in t.secret_files.items() if f and f.endswith("_ca")]
            base += ["--tls-ca", cas[0] if cas else ca]
        token = dc.flag_value(t.args, "--auth_token_file")
        r, real = run(base + (["--token-file", token] if token else []) + ["info"])
        if r.returncode != 0 or ("auth required" not in r.stdout) != (token is None):
            bad.append(f"{t.name}: {shlex.join(real)} -> exit {r.returncode}: {r.stdout} {r.stderr}")
        if token:
            r, real = run(base + ["list"])
            if r.returncode != 7:
                bad.append(f"{t.name}: without the token {shlex.join(real)} -> exit "
                           f"{r.returncode}, want 7 (unauthenticated)")
        start = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        try:
            rc = proc.wait(timeout=t.stop_grace or 10)
        except subprocess.TimeoutExpired:
            rc = None
        took = time.monotonic() - start
        if rc != 0:
            bad.append(f"{t.name}: SIGTERM -> exit {rc} after {took:.1f} s, want 0 within "
                       f"{t.stop_grace} s")
        else:
            print(f"live {t.name}: probes SERVING, API with secrets ok, SIGTERM -> exit 0 in "
                  f"{took * 1000:.0f} ms")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return bad


# The time a startup probe must allow sphd to restore its state directory, per million
# particles: ten times the 1.0-1.9 s measured for 1.29 M (docs/benchmarks.md, "The state
# directory"), for slower (network) volumes.
STARTUP_SECONDS_PER_MILLION = 10


# ---- self-test: the checks catch broken files ----
def self_test(checker, d):
    def mutated(fn):
        m = copy.deepcopy(d)
        fn(m)
        return checker.all(m)

    def pod_spec(m, fname="deployment.yaml"):
        return [w for w in m["k8s"][fname] if w["kind"] in ("Deployment", "StatefulSet")][0][
            "spec"]["template"]["spec"]

    def k8s_container(m, fname="deployment.yaml"):
        return pod_spec(m, fname)["containers"][0]

    def dockerfile(m, old, new):
        text = open(os.path.join(m["root"], "deploy/Dockerfile")).read()
        assert old in text, old
        m["dockerfile"] = dc.Dockerfile(text.replace(old, new))

    def compose_sphd(m):
        return m["compose"]["services"]["sphd"]

    def grpc_probe(m):
        probe = k8s_container(m)["livenessProbe"]
        del probe["exec"]
        probe["grpc"] = {"port": 50051}

    cases = [
        ("compose port", "exposes port 50052",
         lambda m: compose_sphd(m).update(ports=["127.0.0.1:50051:50052"])),
        ("misspelt sphd flag", "sphd has no flag --tls_cert",
         lambda m: k8s_container(m)["args"].__setitem__(4, "--tls_cert=/etc/sphd/tls/tls.crt")),
        ("probe without CA", "has no --tls-ca",
         lambda m: k8s_container(m)["readinessProbe"]["exec"].update(
             command=["/usr/local/bin/sphctl", "--server", "localhost:50051", "health"])),
        ("probe on another port", "sphd listens on port 50051",
         lambda m: k8s_container(m, "statefulset.yaml")["livenessProbe"]["exec"]["command"].__setitem__(
             2, "localhost:8080")),
        ("probe not health", "want the health command",
         lambda m: compose_sphd(m)["healthcheck"].update(test=["CMD", "/usr/local/bin/sphctl", "info"])),
        ("kubelet grpc probe with TLS", "speaks plaintext", grpc_probe),
        ("short grace", "is not longer than --shutdown_grace",
         lambda m: [w for w in m["k8s"]["deployment.yaml"] if w["kind"] == "Deployment"][0][
             "spec"]["template"]["spec"].update(terminationGracePeriodSeconds=5)),
        ("token not from a secret", "is not a mounted secret file",
         lambda m: compose_sphd(m)["command"].__setitem__(2, "--auth_token_file=/etc/token")),
        ("EXPOSE differs", "sphd listens on 0.0.0.0:50051, want 0.0.0.0:9000",
         lambda m: dockerfile(m, "EXPOSE 50051", "EXPOSE 9000")),
        ("shell-form entrypoint", "want exec form",
         lambda m: dockerfile(m, 'ENTRYPOINT ["/usr/local/bin/sphd", "--listen=0.0.0.0:50051", '
                              '"--state_dir=/var/lib/sphd"]',
                              "ENTRYPOINT /usr/local/bin/sphd --listen=0.0.0.0:50051")),
        ("root user", "non-root uid", lambda m: dockerfile(m, "USER 10001:10001", "USER 0")),
        ("scenes from before the move", "the image does not carry scenes/",
         lambda m: dockerfile(m, "COPY scenes/*.json", "COPY client/scenes/*.json")),
        ("core budget", "differs from the CPU limit",
         lambda m: k8s_container(m)["resources"]["limits"].update(cpu="8")),
        ("job on the wrong port", "want sphd:50051",
         lambda m: m["compose"]["services"]["example"]["command"].__setitem__(0, "--server=sphd:50052")),
        ("two pod specs", "containers differ",
         lambda m: k8s_container(m, "statefulset.yaml")["args"].append("--log_level=debug")),
        ("state dir on the read-only root", "is not on a persistent volume",
         lambda m: k8s_container(m, "statefulset.yaml")["volumeMounts"].pop()),
        ("state dir on a bind mount", "is not on a persistent volume (mounted there: bind mount)",
         lambda m: compose_sphd(m).update(volumes=["./state:/var/lib/sphd"])),
        ("state dir on an emptyDir", "(mounted there: emptyDir)",
         lambda m: pod_spec(m)["volumes"].__setitem__(-1, {"name": "state", "emptyDir": {}})),
        ("no startup probe", "no startupProbe: with --state_dir",
         lambda m: [k8s_container(m, f).pop("startupProbe")
                    for f in ("deployment.yaml", "statefulset.yaml")]),
        ("short startup window", "startupProbe allows 15 s",
         lambda m: [k8s_container(m, f)["startupProbe"].update(failureThreshold=3)
                    for f in ("deployment.yaml", "statefulset.yaml")]),
        ("startup probe not health", "want the health command",
         lambda m: k8s_container(m)["startupProbe"]["exec"]["command"].__setitem__(-1, "info")),
        ("not headless", "not a headless Service",
         lambda m: [s for s in m["k8s"]["statefulset.yaml"] if s["kind"] == "Service"][0][
             "spec"].pop("clusterIP")),
    ]
    failures = []
    for name, expect, fn in cases:
        got = mutated(fn)
        if not any(expect in p for p in got):
            failures.append(f"self-test '{name}': expected a problem containing {expect!r}, got {got}")
    print(f"self-test: {len(cases) - len(failures)} of {len(cases)} broken copies caught")
    return failures


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    sphd, sphctl, root = sys.argv[1:]
    d = dc.load_all(root)
    checker = Checker(sphd_help(sphd), *sphctl_help(sphctl))
    problems = checker.all(d)
    print(f"static: {len(dc.targets(d))} targets, {len(problems)} problems")
    if not problems:
        problems += self_test(checker, d)
        problems += live(d, sphd, sphctl, checker.sphd_flags)
    for p in problems:
        print("FAIL:", p)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
