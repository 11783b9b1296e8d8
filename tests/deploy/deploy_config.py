"""What the deployment files tell sphd: the image's entrypoint, port and health check
(deploy/Dockerfile), and for each place that runs the server (the compose service, the k8s
Deployment and StatefulSet) its flags, the secret files it mounts, and its health probes.

check_deploy_yaml.py checks these against the real sphd and sphctl; .ci/container.sh runs the
image with them (`deploy_config.py shell TARGET SECRETS_DIR` prints bash arrays to eval).
"""
import json
import os
import re
import shlex
import sys

import yaml


class Dockerfile:
    """The instructions of deploy/Dockerfile, split by stage."""

    def __init__(self, text):
        self.stages = []  # [{"from": image, "name": alias or None, "ins": [(KEY, args)]}]
        logical, cur = [], ""
        for raw in text.splitlines():
            line = raw.rstrip()
            if not cur and (not line.strip() or line.lstrip().startswith("#")):
                continue
            if cur and line.lstrip().startswith("#"):
                continue  # a comment inside a continued instruction
            if line.endswith("\\"):
                cur += line[:-1] + " "
                continue
            logical.append((cur + line).strip())
            cur = ""
        if cur:
            logical.append(cur.strip())
        for ins in logical:
            key, _, rest = ins.partition(" ")
            key = key.upper()
            rest = rest.strip()
            if key == "FROM":
                parts = rest.split()
                name = parts[2] if len(parts) >= 3 and parts[1].upper() == "AS" else None
                self.stages.append({"from": parts[0], "name": name, "ins": []})
            elif self.stages:
                self.stages[-1]["ins"].append((key, rest))

    @property
    def final(self):
        return self.stages[-1]

    def last(self, key, stage=None):
        """The final stage's last `key` instruction's arguments, or None."""
        hits = [a for k, a in (stage or self.final)["ins"] if k == key]
        return hits[-1] if hits else None

    def all(self, key, stage):
        return [a for k, a in stage["ins"] if k == key]

    @staticmethod
    def exec_form(args):
        """The JSON array of an exec-form instruction, or None for shell form."""
        try:
            v = json.loads(args)
        except (TypeError, ValueError):
            return None
        return v if isinstance(v, list) and all(isinstance(x, str) for x in v) else None

    def healthcheck(self):
        """(options dict, exec-form command) of the final stage's HEALTHCHECK."""
        args = self.last("HEALTHCHECK")
        if args is None:
            return None, None
        opts = {}
        while args.startswith("--"):
            opt, _, args = args.partition(" ")
            k, _, v = opt[2:].partition("=")
            opts[k] = v
            args = args.strip()
        if not args.upper().startswith("CMD"):
            return opts, None
        return opts, self.exec_form(args[3:].strip())


def flag_value(argv, name):
    """The value of --name in an argv list (the last one wins, as with abseil), or None."""
    value = None
    for i, a in enumerate(argv):
        if a == name and i + 1 < len(argv):
            value = argv[i + 1]
        elif a.startswith(name + "="):
            value = a[len(name) + 1 :]
    return value


def flag_names(argv):
    """The --flag names an argv list uses."""
    return [a.split("=", 1)[0] for a in argv if a.startswith("-")]


def parse_seconds(v):
    """Compose durations ("15s", "1m30s") or plain numbers, in seconds."""
    if isinstance(v, (int, float)):
        return float(v)
    total, found = 0.0, False
    for num, unit in re.findall(r"([0-9.]+)(ms|us|h|m|s)", str(v)):
        total += float(num) * {"h": 3600, "m": 60, "s": 1, "ms": 1e-3, "us": 1e-6}[unit]
        found = True
    if not found:
        raise ValueError(f"not a duration: {v!r}")
    return total


class Target:
    """One place that runs the image's sphd: its flags, mounted secret files and probes."""

    def __init__(self, name):
        self.name = name
        self.args = []  # sphd flags after the image's entrypoint
        self.secret_files = {}  # path in the container -> file under deploy/secrets/
        self.probes = {}  # probe name -> argv run inside the container
        self.container_port = None  # the port the workload exposes for gRPC
        self.stop_grace = None  # seconds between SIGTERM and SIGKILL
        # Writable mounts: path in the container -> what backs it ("named volume NAME",
        # "bind mount", "claim template NAME", "claim NAME", "emptyDir", ...).
        self.writable_mounts = {}


def load_all(root):
    """Everything the checks and the container test need, from the repository at `root`."""
    d = {"root": root}
    with open(os.path.join(root, "deploy/Dockerfile")) as f:
        d["dockerfile"] = Dockerfile(f.read())
    with open(os.path.join(root, "deploy/docker-compose.yml")) as f:
        d["compose"] = yaml.safe_load(f)
    d["k8s"] = {}
    d["k8s_text"] = {}
    kdir = os.path.join(root, "deploy/k8s")
    for fn in sorted(os.listdir(kdir)):
        if fn.endswith((".yaml", ".yml")):
            with open(os.path.join(kdir, fn)) as f:
                text = f.read()
            d["k8s_text"][fn] = text
            d["k8s"][fn] = [doc for doc in yaml.safe_load_all(text) if doc]
    return d


def k8s_secret_sources(text):
    """{secret name: {key: file under deploy/secrets/}} from the `kubectl create secret
    generic NAME --from-file=KEY=deploy/secrets/FILE ...` commands in a manifest's comments."""
    joined = re.sub(r"\\\n#\s*", " ", text)
    out = {}
    for m in re.finditer(r"kubectl create secret generic (\S+)((?: +--from-file=\S+)+)", joined):
        keys = {}
        for k, f in re.findall(r"--from-file=([^=\s]+)=deploy/secrets/(\S+)", m.group(2)):
            keys[k] = f
        out[m.group(1)] = keys
    return out


def compose_target(d, service="sphd"):
    c = d["compose"]
    svc = c["services"][service]
    t = Target(f"compose:{service}")
    cmd = svc.get("command", [])
    t.args = shlex.split(cmd) if isinstance(cmd, str) else list(cmd)
    top = c.get("secrets") or {}
    for s in svc.get("secrets") or []:
        src, target = (s, s) if isinstance(s, str) else (s["source"], s.get("target", s["source"]))
        path = target if target.startswith("/") else "/run/secrets/" + target
        f = (top.get(src) or {}).get("file")
        if f:
            t.secret_files[path] = os.path.basename(f)
    hc = svc.get("healthcheck")
    if hc and hc.get("test"):
        test = hc["test"]
        if isinstance(test, list) and test and test[0] in ("CMD", "CMD-SHELL"):
            t.probes["healthcheck"] = test[1:] if test[0] == "CMD" else ["sh", "-c", test[1]]
    for p in svc.get("ports") or []:
        t.container_port = int(str(p).rsplit(":", 1)[-1].split("/")[0])
    if "stop_grace_period" in svc:
        t.stop_grace = parse_seconds(svc["stop_grace_period"])
    named = c.get("volumes") or {}
    for v in svc.get("volumes") or []:
        if isinstance(v, str):
            parts = v.split(":")
            src, dst, mode = parts[0], parts[1] if len(parts) > 1 else parts[0], parts[2:]
            if "ro" in mode:
                continue
        else:
            src, dst = v.get("source", ""), v.get("target", "")
            if v.get("read_only"):
                continue
        t.writable_mounts[dst] = f"named volume {src}" if src in named else "bind mount"
    return t


def k8s_workloads(d):
    """[(file, workload doc)] for every Deployment and StatefulSet."""
    return [
        (fn, doc)
        for fn, docs in d["k8s"].items()
        for doc in docs
        if doc.get("kind") in ("Deployment", "StatefulSet")
    ]


def k8s_target(d, fn, w):
    spec = w["spec"]["template"]["spec"]
    c = spec["containers"][0]
    t = Target(f"k8s:{fn}:{w['kind']}/{w['metadata']['name']}")
    t.args = list(c.get("args", []))
    sources = {}
    for text in d["k8s_text"].values():
        sources.update(k8s_secret_sources(text))
    volumes = {v["name"]: v for v in spec.get("volumes", [])}
    for m in c.get("volumeMounts", []):
        v = volumes.get(m["name"], {})
        if "secret" not in v:
            continue
        name = v["secret"]["secretName"]
        items = v["secret"].get("items")
        keys = {i["key"]: i["path"] for i in items} if items else {k: k for k in sources.get(name, {})}
        for key, rel in keys.items():
            f = sources.get(name, {}).get(key)
            t.secret_files[m["mountPath"].rstrip("/") + "/" + rel] = f
    for probe in ("readinessProbe", "livenessProbe", "startupProbe"):
        p = c.get(probe)
        if p and "exec" in p:
            t.probes[probe] = list(p["exec"]["command"])
        elif p and "grpc" in p:
            t.probes[probe] = ["grpc", str(p["grpc"]["port"]), p["grpc"].get("service", "")]
    for port in c.get("ports", []):
        if port.get("name") == "grpc":
            t.container_port = int(port["containerPort"])
    templates = {v["metadata"]["name"] for v in w["spec"].get("volumeClaimTemplates") or []}
    for m in c.get("volumeMounts", []):
        if m.get("readOnly"):
            continue
        v = volumes.get(m["name"], {})
        if m["name"] in templates:
            kind = f"claim template {m['name']}"
        elif "persistentVolumeClaim" in v:
            kind = f"claim {v['persistentVolumeClaim'].get('claimName')}"
        else:
            kind = next((k for k in v if k != "name"), "nothing")
        t.writable_mounts[m["mountPath"]] = kind
    if "terminationGracePeriodSeconds" in spec:
        t.stop_grace = float(spec["terminationGracePeriodSeconds"])
    return t


def targets(d):
    """Every place the deployment files run sphd."""
    out = [compose_target(d)]
    out += [k8s_target(d, fn, w) for fn, w in k8s_workloads(d)]
    return out


def shell(target_name, secrets_dir, root):
    """Bash assignments for .ci/container.sh: the podman mounts for the target's secret files,
    sphd's arguments, and each probe's argv."""
    d = load_all(root)
    matches = [t for t in targets(d) if t.name == target_name or t.name.startswith(target_name)]
    if not matches:
        sys.exit(f"deploy_config: no target {target_name} (have {[t.name for t in targets(d)]})")
    t = matches[0]
    mounts = []
    for path, f in sorted(t.secret_files.items()):
        if f is None:
            sys.exit(f"deploy_config: {t.name}: no source file for {path}")
        mounts += ["-v", f"{os.path.abspath(os.path.join(secrets_dir, f))}:{path}:ro"]
    q = lambda xs: " ".join(shlex.quote(x) for x in xs)
    print(f"target_name={shlex.quote(t.name)}")
    print(f"mounts=({q(mounts)})")
    print(f"sphd_args=({q(t.args)})")
    print(f"probe_names=({q(sorted(t.probes))})")
    for name, argv in sorted(t.probes.items()):
        print(f"probe_{name}=({q(argv)})")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "shell":
        here = os.path.dirname(os.path.abspath(__file__))
        shell(sys.argv[2], sys.argv[3], os.path.normpath(os.path.join(here, "../..")))
    else:
        sys.exit("usage: deploy_config.py shell TARGET SECRETS_DIR   (TARGET: compose, k8s:...)")
