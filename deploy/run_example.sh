#!/usr/bin/env bash
# The main job: start sphd on a free loopback port, run an example scene through it with sphctl,
# write its frames (VTK .vtp + a .pvd time series for ParaView), and stop the server.
#
#   deploy/run_example.sh [SCENE.json] [UNTIL_S] [EVERY_S] [OUT_DIR]
#   (defaults: scenes/dam_break_2d.json 1.0 0.05 frames)
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${1:-scenes/dam_break_2d.json}
until=${2:-1.0}
every=${3:-0.05}
out=${4:-frames}

port_file=$(mktemp)
build/bin/sphd --listen 127.0.0.1:0 --port_file "$port_file" --threads_per_session 2 \
  --log_level warn &
sphd_pid=$!
trap 'kill -TERM $sphd_pid 2>/dev/null; wait $sphd_pid 2>/dev/null; rm -f "$port_file"' EXIT
for _ in $(seq 200); do [ -s "$port_file" ] && break; sleep 0.05; done
server=127.0.0.1:$(cat "$port_file")
build/bin/sphctl --server "$server" health > /dev/null
build/bin/sphctl --server "$server" run "$scene" --until "$until" --every "$every" \
  --format vtp --fields position,velocity,density,pressure --out "$out"
echo "open $out/frames.pvd in ParaView"
