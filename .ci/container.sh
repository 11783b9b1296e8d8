#!/usr/bin/env bash
# CI, container stage (after .ci/run's build and tests; needs build/bin/sphctl): builds
# deploy/Dockerfile with rootful podman from Debian's archive and tests the image for real.
#
#   1. podman, runc and debootstrap from Debian's archive; podman set to runc and to ulimits
#      this machine allows (/etc/containers/containers.conf; only those two keys are touched).
#   2. The base image, made here (there is no registry): debootstrap --variant=minbase bookworm
#      from the mirror the machine's apt sources name, imported and tagged
#      docker.io/library/debian:bookworm-slim, slimmed as Debian's -slim images are (no docs,
#      manual pages or translations). The rootfs tarball is cached under build/container/.
#   3. podman build --pull=never of deploy/Dockerfile (sphd compiled from source in the image).
#   4. The image as it is: published on 127.0.0.1, healthy by its own HEALTHCHECK, driven from
#      the host by build/bin/sphctl (health, a short run writing frames), non-root, and
#      `podman stop` ends it by SIGTERM with exit 0 well inside the stop timeout.
#   5. The image as deploy/docker-compose.yml and deploy/k8s/deployment.yaml run it: their sphd
#      flags, their secret files mounted where they mount them (deploy/dev_secrets.sh), a
#      read-only root, no capabilities; their health check and probes run in the container,
#      sphctl with the token and CA from the host, refused without the token; stopped the same way.
#   6. Sessions on a volume outlive the container: a session stepped with a write every 10 steps,
#      the container killed with SIGKILL and removed, a new one on the same named volume: the
#      session is back under its name at the step of its last write (20 of 25).
#
# Idempotent: it replaces its own containers and image tag, and re-imports the base only when the
# tarball changed. Prints what it measured (image size, build time, start-to-healthy, stop).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
work=build/container
mkdir -p "$work"
log() { echo "container: $*"; }
die() { echo "container: FAIL: $*" >&2; exit 1; }
now_ms() { date +%s%3N; }
image=localhost/sphd:ci
base=docker.io/library/debian:bookworm-slim
stop_timeout=20
[ -x build/bin/sphctl ] || die "build/bin/sphctl missing: run .ci/run's build first"

# ---- 1. podman ----
as_root=()
[ "$(id -u)" = 0 ] || as_root=(sudo)
missing=()
for p in podman runc debootstrap openssl python3-yaml; do
  [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)" = "install ok installed" ] || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  log "installing ${missing[*]}"
  "${as_root[@]}" apt-get update -qq
  "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive \
    apt-get install -y -qq --no-install-recommends "${missing[@]}" > /dev/null
fi
# crun (podman's default) refuses this machine's hybrid cgroup layout, and podman's default
# ulimits cannot be set here: set the two keys, keep anything else the file has.
"${as_root[@]}" /usr/bin/python3 - /etc/containers/containers.conf <<'EOF'
import os, re, sys
path = sys.argv[1]
want = {"engine": {"runtime": '"runc"'},
        "containers": {"default_ulimits": '["nofile=20000:20000", "nproc=32768:32768"]'}}
lines = open(path).read().splitlines() if os.path.exists(path) else []
for section, keys in want.items():
    for key, value in keys.items():
        start = next((i for i, l in enumerate(lines) if l.strip() == f"[{section}]"), None)
        if start is None:
            lines += ["", f"[{section}]"]
            start = len(lines) - 1
        end = next((i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")),
                   len(lines))
        hit = next((i for i in range(start + 1, end) if re.match(rf"\s*{key}\s*=", lines[i])), None)
        if hit is None:
            lines.insert(start + 1, f"{key} = {value}")
        else:  # replace the old value, a multi-line array included
            last = hit
            while lines[hit].count("[") > "".join(lines[hit:last + 1]).count("]") and last + 1 < end:
                last += 1
            lines[hit:last + 1] = [f"{key} = {value}"]
os.makedirs(os.path.dirname(path), exist_ok=True)
open(path, "w").write("\n".join(lines).strip() + "\n")
EOF
[ "$(podman info --format '{{.Host.OCIRuntime.Name}}')" = runc ] || die "podman does not use runc"

# ---- 2. the base image ----
# The Debian archive and the bookworm suites the machine's apt sources name (deb822 or one-line).
read_sources() {
  /usr/bin/python3 - "$@" <<'EOF'
import glob, re, sys
entries = []  # (uri, suite, components)
files = glob.glob("/etc/apt/sources.list") + sorted(glob.glob("/etc/apt/sources.list.d/*.list"))
for f in files:
    for line in open(f):
        m = re.match(r"\s*deb\s+(?:\[[^\]]*\]\s+)?(\S+)\s+(\S+)\s+(.*)", line)
        if m:
            entries.append((m.group(1), m.group(2), m.group(3).split("#")[0].split()))
for f in sorted(glob.glob("/etc/apt/sources.list.d/*.sources")):
    for stanza in re.split(r"\n\s*\n", open(f).read()):
        fields = {}
        for line in stanza.splitlines():
            m = re.match(r"([A-Za-z-]+):\s*(.*)", line)
            if m:
                fields[m.group(1).lower()] = m.group(2).split()
        if "deb" not in fields.get("types", []) or fields.get("enabled", ["yes"])[0] == "no":
            continue
        for uri in fields.get("uris", []):
            for suite in fields.get("suites", []):
                entries.append((uri, suite, fields.get("components", ["main"])))
bookworm = [e for e in entries if e[1].startswith("bookworm")]
if sys.argv[1] == "mirror":
    main = [e for e in bookworm if e[1] == "bookworm"]
    if not main:
        sys.exit("container: no 'bookworm' suite in the machine's apt sources")
    print(main[0][0])
else:  # the image's sources.list: the same archive, suites and security mirror as the host
    for uri, suite, comps in bookworm:
        print(f"deb {uri} {suite} {' '.join(comps)}")
EOF
}
# slim_rootfs DIR: as Debian's official -slim images (debuerreotype's slimify), no documentation,
# manual pages or translations, now or in packages installed later. Refuses anything but a
# debootstrap folder under /var/tmp, never the machine's own /usr/share.
slim_rootfs() {
  local root=$1
  case "$root" in /var/tmp/sphd-rootfs.?*) ;; *) die "slim_rootfs: refusing '$root'" ;; esac
  [ -f "$root/etc/debian_version" ] && [ -d "$root/usr/share/doc" ] || die "slim_rootfs: $root is no rootfs"
  printf '%s\n' 'path-exclude /usr/share/doc/*' 'path-include /usr/share/doc/*/copyright' \
    'path-exclude /usr/share/info/*' 'path-exclude /usr/share/locale/*' \
    'path-exclude /usr/share/man/*' 'path-exclude /usr/share/lintian/overrides/*' |
    "${as_root[@]}" tee "$root/etc/dpkg/dpkg.cfg.d/slim" > /dev/null
  "${as_root[@]}" find "$root/usr/share/doc" -mindepth 1 ! -type d ! -name copyright -delete
  "${as_root[@]}" find "$root/usr/share/doc" -mindepth 1 -type d -empty -delete
  "${as_root[@]}" find "$root/usr/share/info" "$root/usr/share/locale" "$root/usr/share/man" \
    "$root/usr/share/lintian/overrides" -mindepth 1 -maxdepth 1 -exec rm -rf {} + 2> /dev/null || true
}
mirror=$(read_sources mirror)
tarball=$work/bookworm-minbase.tar
if [ ! -s "$tarball" ] || [ "$(cat "$tarball.mirror" 2>/dev/null)" != "$mirror" ]; then
  log "debootstrap --variant=minbase bookworm from $mirror"
  t0=$(date +%s)
  rootfs=$(mktemp -d /var/tmp/sphd-rootfs.XXXXXX)
  trap 'rm -rf "$rootfs"' EXIT
  "${as_root[@]}" debootstrap --variant=minbase bookworm "$rootfs" "$mirror" > "$work/debootstrap.log" 2>&1 ||
    { tail -20 "$work/debootstrap.log"; die "debootstrap failed"; }
  read_sources list | "${as_root[@]}" tee "$rootfs/etc/apt/sources.list" > /dev/null
  slim_rootfs "$rootfs"
  "${as_root[@]}" tar -C "$rootfs" --numeric-owner \
    --exclude='./var/cache/apt/archives/*.deb' --exclude='./var/lib/apt/lists/*' \
    -cf "$tarball.tmp" .
  mv "$tarball.tmp" "$tarball"
  echo "$mirror" > "$tarball.mirror"
  "${as_root[@]}" rm -rf "$rootfs"
  trap - EXIT
  log "base rootfs in $(( $(date +%s) - t0 )) s"
fi
sum=$(sha256sum "$tarball" | cut -c1-64)
have=$(podman image inspect --format '{{index .Labels "org.sphd.rootfs-sha256"}}' "$base" 2>/dev/null || true)
if [ "$have" != "$sum" ]; then
  log "importing the rootfs as $base"
  podman import -q --change "LABEL org.sphd.rootfs-sha256=$sum" --change 'CMD ["bash"]' \
    "$tarball" "$base" > /dev/null
fi

# ---- 3. the image ----
log "podman build deploy/Dockerfile (compiles sphd and sphctl, -j2)"
t0=$(date +%s)
podman build --pull=never --format docker --layers=false -f deploy/Dockerfile -t "$image" . \
  > "$work/build.log" 2>&1 || { tail -40 "$work/build.log"; die "podman build failed"; }
build_s=$(( $(date +%s) - t0 ))
# Earlier bases and images of this script, now untagged, carry its label: remove them (images
# before the bases they were built on, hence the passes). Nothing tagged, nothing unlabelled.
for _ in 1 2 3; do
  stale=$(podman images --filter dangling=true --filter label=org.sphd.rootfs-sha256 --format '{{.ID}}')
  [ -n "$stale" ] || break
  for id in $stale; do podman rmi "$id" > /dev/null 2>&1 || true; done
done
size_mb=$(( $(podman image inspect --format '{{.Size}}' "$image") / 1000000 ))
log "image $image: $size_mb MB, built in $build_s s"

# ---- 4 and 5. running it ----
free_port() { /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
summary=()
containers=()
cleanup() { for c in "${containers[@]}"; do podman rm -f -t 0 "$c" > /dev/null 2>&1 || true; done; }
trap cleanup EXIT

# podman schedules health checks with systemd timers; this machine has no systemd, so podman logs
# an error for each timer, and the checks are run here with `podman healthcheck run` instead.
no_timer_noise() { "$@" 2> >(grep -v 'unable to get systemd connection' >&2); }

# run_container NAME [podman run options...] -- [sphd args...]: runs the image and waits until
# its health check passes.
run_container() {
  local name=$1; shift
  local opts=() ; while [ "$1" != -- ]; do opts+=("$1"); shift; done; shift
  podman rm -f -t 0 "$name" > /dev/null 2>&1 || true
  containers+=("$name")
  port=$(free_port)
  local t0; t0=$(now_ms)
  no_timer_noise podman run -d --name "$name" -p "127.0.0.1:$port:50051" "${opts[@]}" "$image" \
    "$@" > /dev/null
  for _ in $(seq 300); do
    podman healthcheck run "$name" > /dev/null 2>&1 && break
    [ "$(podman inspect --format '{{.State.Running}}' "$name")" = true ] ||
      { podman logs "$name" | tail -20; die "$name exited: $(podman inspect --format '{{.State.ExitCode}}' "$name")"; }
    sleep 0.1
  done
  healthy_ms=$(( $(now_ms) - t0 ))
  status=$(podman inspect --format '{{.State.Health.Status}}' "$name")
  [ "$status" = healthy ] || { podman logs "$name" | tail -20; die "$name: health status '$status'"; }
  [ "$(podman exec "$name" id -u)" != 0 ] || die "$name: sphd runs as root"
  log "$name: healthy $healthy_ms ms after podman run (127.0.0.1:$port, uid $(podman exec "$name" id -u))"
}

# stop_container NAME: podman stop must end sphd by SIGTERM (exit 0, its log says so) well inside the timeout.
stop_container() {
  local name=$1 t0 ms rc logs own
  t0=$(now_ms)
  no_timer_noise podman stop -t "$stop_timeout" "$name" > /dev/null
  ms=$(( $(now_ms) - t0 ))
  rc=$(podman inspect --format '{{.State.ExitCode}}' "$name")
  # (Logs read whole first: with pipefail, `podman logs | grep -q` fails when grep quits early.)
  logs=$(podman logs "$name" 2>&1)
  grep -q "SIGTERM received" <<< "$logs" || { tail <<< "$logs"; die "$name: no SIGTERM in its log"; }
  [ "$rc" = 0 ] || die "$name: exit $rc after podman stop (137 = SIGKILL)"
  [ "$ms" -lt $(( stop_timeout * 1000 / 2 )) ] || die "$name: podman stop took $ms ms (timeout $stop_timeout s)"
  # sphd's own part, from its log's time stamps: "SIGTERM received" to "sphd stopped".
  own=$(/usr/bin/python3 -c '
import datetime, re, sys
t = {}
for line in sys.stdin:
    m = re.match(r"\[(\S+ \S+)\] \[\w+\] (SIGTERM received|sphd stopped)", line)
    if m:
        t[m.group(2)] = datetime.datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S.%f")
print(round((t["sphd stopped"] - t["SIGTERM received"]).total_seconds() * 1000) if len(t) == 2 else "?")' <<< "$logs")
  log "$name: podman stop -> SIGTERM, exit $rc in $ms ms (timeout $stop_timeout s; sphd's own shutdown $own ms)"
  summary+=("$name: healthy $healthy_ms ms after podman run; podman stop $ms ms (sphd $own ms), exit $rc")
}

frames_ok() { test -s "$1/frame_000002.vtp" && test -s "$1/frames.pvd" || die "no frames in $1"; }

# 4. The image as it is.
run_container sphd-ci-image --
build/bin/sphctl --server "127.0.0.1:$port" health > /dev/null
rm -rf build/ci-container-frames
build/bin/sphctl -q --server "127.0.0.1:$port" run scenes/dam_break_2d.json --until 0.1 \
  --every 0.05 --format vtp --fields position,velocity --out build/ci-container-frames > /dev/null
frames_ok build/ci-container-frames
stop_container sphd-ci-image

# 5. As compose and Kubernetes run it: their flags, secret files, health checks and probes.
secrets=$work/secrets
bash deploy/dev_secrets.sh "$secrets" > /dev/null
ctl=(build/bin/sphctl --server "localhost:PORT" --tls-ca "$secrets/sphd_tls_ca")
for target in compose k8s:deployment.yaml; do
  for v in "${!probe_@}"; do unset "$v"; done
  eval "$(/usr/bin/python3 tests/deploy/deploy_config.py shell "$target" "$secrets")"
  name=sphd-ci-${target%%.*}; name=${name/:/-}
  # The container's health check: compose's own, or for Kubernetes its readiness probe.
  declare -n check=probe_${probe_names[0]}
  [ -z "${probe_healthcheck+x}" ] || declare -n check=probe_healthcheck
  [ -z "${probe_readinessProbe+x}" ] || declare -n check=probe_readinessProbe
  health=(--health-cmd "$(/usr/bin/python3 -c 'import json,sys; print(json.dumps(sys.argv[1:]))' "${check[@]}")")
  unset -n check
  run_container "$name" --read-only --cap-drop=ALL --security-opt=no-new-privileges "${mounts[@]}" \
    "${health[@]}" -- "${sphd_args[@]}"
  for p in "${probe_names[@]}"; do
    declare -n argv="probe_$p"
    podman exec "$name" "${argv[@]}" > /dev/null || die "$name: $p (${argv[*]}) failed"
    unset -n argv
  done
  c=("${ctl[@]/PORT/$port}")
  info=$("${c[@]}" --token-file "$secrets/sphd_token" info)
  grep -q "auth required" <<< "$info" || die "$name: auth is off ($info)"
  rc=0; "${c[@]}" list > /dev/null 2>&1 || rc=$?
  [ "$rc" = 7 ] || die "$name: a call without the token gave exit $rc, want 7"
  out=build/ci-container-frames-${name#sphd-ci-}
  rm -rf "$out"
  "${c[@]}" -q --token-file "$secrets/sphd_token" run scenes/dam_break_2d.json --until 0.1 \
    --every 0.05 --format vtp --out "$out" > /dev/null
  frames_ok "$out"
  log "$name ($target_name): probes ${probe_names[*]} pass in the container; TLS + token from the host"
  stop_container "$name"
done

# 6. Sessions on a volume outlive the container (issue 17): a session stepped in one container,
# the container killed with SIGKILL (no shutdown write) and removed, then a new container on the
# same named volume: the session is back under its name, at the step of its last write.
vol=sphd-ci-state
podman volume rm -f "$vol" > /dev/null 2>&1 || true
run_container sphd-ci-volume -v "$vol:/var/lib/sphd" -- --checkpoint_every_steps=10
session=$(build/bin/sphctl --server "127.0.0.1:$port" create scenes/dam_break_2d.json)
build/bin/sphctl --server "127.0.0.1:$port" step "$session" --steps 25 > /dev/null
no_timer_noise podman kill -s KILL sphd-ci-volume > /dev/null
no_timer_noise podman rm -f -t 0 sphd-ci-volume > /dev/null
run_container sphd-ci-volume-again -v "$vol:/var/lib/sphd" --
info=$(build/bin/sphctl --server "127.0.0.1:$port" --json get "$session") ||
  die "$session is gone after kill -9 and a new container on volume $vol"
back=$(/usr/bin/python3 -c 'import json, sys; print(json.load(sys.stdin)["diagnostics"].get("step", 0))' <<< "$info")
[ "$back" -ge 20 ] && [ "$back" -le 25 ] ||
  die "$session came back at step $back after kill -9 (its last write was at step 20)"
log "sphd-ci-volume: $session back at step $back after kill -9 and a new container on volume $vol"
summary+=("sessions on volume $vol: back at step $back of 25 after kill -9 and a new container")
stop_container sphd-ci-volume-again
podman volume rm -f "$vol" > /dev/null

log "summary: image $size_mb MB, build $build_s s"
for s in "${summary[@]}"; do log "summary: $s"; done
log "done in $(( $(date +%s) - start )) s"
