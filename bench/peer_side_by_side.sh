#!/usr/bin/env bash
# sphd against SPlisHSPlasH, side by side in one sitting (docs/benchmarks.md, "Side by side").
#
#   bench/peer_side_by_side.sh [--peer DIR] [--build DIR] [--reps K] [--threads N]
#                              [--t2d SECONDS] [--t3d SECONDS] [--scenes 2d,3d] [--no-dfsph]
#                              [--out DIR]
#
# For each reference scene (2D r = 0.005, 3D r = 0.0125: scenes/benchmarks/dam_break_*.json and
# the same set-up written in SPlisHSPlasH's scene format below), it runs, alternately and K times
# (default 3), A = sphd's engine (`sph_bench --to-time T --only ref_... --exact`) and
# B = SPlisHSPlasH's SPHSimulator (--no-gui, stopAt T) with its WCSPH, then (time to solution
# only) its DFSPH. Every run simulates the scene from t = 0 to the same T (default 1 s in 2D,
# 0.5 s in 3D) on N threads (default 2; OMP_NUM_THREADS for the peer). From each run:
#   * stepping wall seconds (time to solution): sphd, the wall time of its steps (the scene's
#     compilation not counted); SPlisHSPlasH, its own "Time sum: SimStep" (boundary sampling and
#     set-up not counted), so both count the stepping alone;
#   * ns per fluid particle-step = stepping seconds / (steps x fluid particles), both over the
#     same simulated interval;
#   * the process's whole wall time, for reference;
#   * CPU core-seconds of stepping (user + sys of the process, /usr/bin/time, less those of a
#     run to T0 = 1/50 of T, which holds the set-up and a few steps), and from them CPU ns per
#     fluid particle-step = core-seconds / (the steps past T0 x fluid). On a loaded machine the
#     wall figures measure the load as much as the code (a preempted thread stalls its team at
#     every barrier); the CPU figures much less so, cleanly at 1 thread (--threads 1; with more,
#     a thread spinning at a barrier counts as busy).
# It prints the load average (uptime) before each run, then a table: median (min-max) per code,
# and the ratios peer / sphd of the medians with the spread (min/max ratio over the pairs
# run back to back).
#
# Needs: build/bin/sph_bench (cmake --build build --target sph_bench) and SPHSimulator
# (bench/build_peer.sh). The peer's settings mirror scenes/benchmarks/ (scenes/README.md):
# particle radius r (spacing 2r), WCSPH stiffness 5e4 Pa, exponent 7, standard viscosity 0.01,
# Akinci 2012 particle boundaries (boundaryHandlingMethod 0) sampled from a box turned inside
# out, gravity -9.81, the CFL step (cflMethod 1, factor 1) capped at 0.04 r s for WCSPH (its
# CFL rule sees only |v|, not the speed of sound, so the cap is the acoustic bound c0 = 18.7 m/s
# gives; our acoustic step at rest is 0.043 r) and at 0.005 s for DFSPH (its example scenes'
# setting), DFSPH tolerances as in its DamBreakModel.json.
set -uo pipefail
HERE=$(cd "$(dirname "$0")/.." && pwd)
PEER=/work/peers/SPlisHSPlasH
BUILD=$HERE/build
REPS=3
THREADS=2
T2D=1.0
T3D=0.5
SCENES=2d,3d
DFSPH=1
OUT=$(mktemp -d /tmp/peer_side_by_side.XXXXXX)
while [[ $# -gt 0 ]]; do
  case $1 in
    --peer) PEER=$2; shift 2 ;;
    --build) BUILD=$2; shift 2 ;;
    --reps) REPS=$2; shift 2 ;;
    --threads) THREADS=$2; shift 2 ;;
    --t2d) T2D=$2; shift 2 ;;
    --t3d) T3D=$2; shift 2 ;;
    --scenes) SCENES=$2; shift 2 ;;
    --no-dfsph) DFSPH=0; shift ;;
    --out) OUT=$2; mkdir -p "$OUT"; shift 2 ;;
    *) echo "usage: $0 [--peer DIR] [--build DIR] [--reps K] [--threads N] [--t2d S] [--t3d S] [--scenes 2d,3d] [--no-dfsph] [--out DIR]" >&2; exit 2 ;;
  esac
done
SIM=$PEER/bin/SPHSimulator
BENCH=$BUILD/bin/sph_bench
[[ -x $SIM ]] || { echo "no SPHSimulator at $SIM (bench/build_peer.sh builds it)" >&2; exit 2; }
[[ -x $BENCH ]] || { echo "no sph_bench at $BENCH" >&2; exit 2; }
BOX=$PEER/data/models/UnitBox.obj
[[ -f $BOX ]] || { echo "no $BOX" >&2; exit 2; }

# peer_scene DIM R METHOD T FILE: the comparison set-up in SPlisHSPlasH's scene format.
peer_scene() {
  local dim=$1 r=$2 method=$3 t=$4 f=$5 cap sim2d scale trans start end
  if [[ $method == 0 ]]; then cap=$(awk "BEGIN{print 0.04*$r}"); else cap=0.005; fi
  if [[ $dim == 2 ]]; then
    sim2d=true; scale="[4, 4, 1]"; trans="[2, 2, 0]"; start="[0, 0, -0.5]"; end="[1.5, 1.5, 0.5]"
  else
    sim2d=false; scale="[4, 3, 1.5]"; trans="[2, 1.5, 0.75]"; start="[0, 0, 0]"; end="[1, 1, 1]"
  fi
  cat > "$f" <<EOF
{
  "Configuration": {
    "sim2D": $sim2d,
    "particleRadius": $r,
    "simulationMethod": $method,
    "boundaryHandlingMethod": 0,
    "gravitation": [0, -9.81, 0],
    "cflMethod": 1,
    "cflFactor": 1,
    "cflMaxTimeStepSize": $cap,
    "stopAt": $t,
    "enablePartioExport": false,
    "enableVTKExport": false,
    "WCSPH": {"stiffness": 50000, "exponent": 7},
    "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.05,
              "maxIterationsV": 100, "maxErrorV": 0.1, "enableDivergenceSolver": true}
  },
  "Materials": [
    {"id": "Fluid", "density0": 1000, "viscosityMethod": 1,
     "Standard viscosity": {"viscosity": 0.01}}
  ],
  "RigidBodies": [
    {"geometryFile": "$BOX", "translation": $trans, "rotationAxis": [1, 0, 0],
     "rotationAngle": 0, "scale": $scale, "isDynamic": false, "isWall": true,
     "mapInvert": true, "mapThickness": 0.0, "mapResolution": [30, 30, 20]}
  ],
  "FluidBlocks": [
    {"denseMode": 0, "start": $start, "end": $end, "translation": [0, 0, 0], "scale": [1, 1, 1]}
  ]
}
EOF
}

load() { cut -d' ' -f1-3 /proc/loadavg; }
now() { date +%s.%N; }

# Each run appends one line to $OUT/runs.txt:
#   code scene rep fluid steps stepping_s ns_per_particle_step process_s load
run_sphd() {  # scene_name dim T rep
  local name=$1 t=$3 rep=$4 log=$OUT/sphd_$1_$4.txt t0 t1 line
  echo "  [load $(load)] sphd $name, rep $rep"
  t0=$(now)
  OMP_NUM_THREADS=$THREADS /usr/bin/time -f '%U %S' -o "$log.cpu" "$BENCH" --threads "$THREADS" --only "$name" --exact --to-time "$t" --trace 0 > "$log" 2>&1
  t1=$(now)
  line=$(grep '^RESULT section=to_time' "$log") || { echo "    sphd failed: $(tail -3 "$log")"; return; }
  local fluid steps wall ns
  fluid=$(sed 's/.*,fluid=\([0-9]*\).*/\1/' <<< "$line")
  steps=$(sed 's/.*,steps=\([0-9]*\).*/\1/' <<< "$line")
  wall=$(sed 's/.*,wall_s=\([0-9.]*\).*/\1/' <<< "$line")
  ns=$(sed 's/.*,ns_per_particle_step=\([0-9.]*\).*/\1/' <<< "$line")
  echo "sphd $name $rep $fluid $steps $wall $ns $(awk "BEGIN{print $t1-$t0}") $(load | cut -d' ' -f1) $(awk '{print $1+$2}' "$log.cpu")" >> "$OUT/runs.txt"
  echo "    fluid $fluid, $steps steps, stepping $wall s, $ns ns/particle-step"
}

run_peer() {  # code(wcsph|dfsph) scene_name dim r T rep
  local code=$1 name=$2 dim=$3 r=$4 t=$5 rep=$6 method=0 scene log t0 t1
  [[ $code == dfsph ]] && method=4
  scene=$OUT/peer_${code}_${name}.json
  peer_scene "$dim" "$r" "$method" "$t" "$scene"
  log=$OUT/${code}_${name}_${rep}.txt
  echo "  [load $(load)] SPlisHSPlasH $code $name, rep $rep"
  t0=$(now)
  (cd "$OUT" && OMP_NUM_THREADS=$THREADS /usr/bin/time -f '%U %S' -o "$log.cpu" "$SIM" --no-gui --output-dir "$OUT/peer_out_$code" "$scene" > "$log" 2>&1)
  t1=$(now)
  local fluid avg sum steps ns
  fluid=$(grep -o 'Number of fluid particles: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*$')
  avg=$(grep -o 'Average time: SimStep: [0-9.e+-]* ms' "$log" | tail -1 | awk '{print $4}')
  sum=$(grep -o 'Time sum: SimStep: [0-9.e+-]* ms' "$log" | tail -1 | awk '{print $4}')
  if [[ -z $fluid || -z $avg || -z $sum ]]; then echo "    SPlisHSPlasH failed: $(tail -3 "$log")"; return; fi
  steps=$(awk "BEGIN{printf \"%d\", $sum/$avg + 0.5}")
  ns=$(awk "BEGIN{print 1e6*$avg/$fluid}")
  echo "$code $name $rep $fluid $steps $(awk "BEGIN{print $sum/1000}") $ns $(awk "BEGIN{print $t1-$t0}") $(load | cut -d' ' -f1) $(awk '{print $1+$2}' "$log.cpu")" >> "$OUT/runs.txt"
  echo "    fluid $fluid, $steps steps, stepping $(awk "BEGIN{print $sum/1000}") s, $ns ns/particle-step"
}

echo "peer_side_by_side: $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, $THREADS threads, $REPS reps, T = $T2D s (2D) / $T3D s (3D)"
echo "  CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "  sphd: $BENCH ($(git -C "$HERE" rev-parse --short HEAD 2>/dev/null))"
echo "  SPlisHSPlasH: $SIM (version $(cat "$PEER/version.txt" 2>/dev/null), commit $(git -C "$PEER" rev-parse --short HEAD 2>/dev/null)), $(grep -q 'USE_DOUBLE_PRECISION:BOOL=ON' "$PEER/build/CMakeCache.txt" 2>/dev/null && echo double || echo single) precision"
echo "  uptime: $(uptime)"
echo "  raw logs: $OUT"
: > "$OUT/runs.txt"
IFS=, read -ra want <<< "$SCENES"
for s in "${want[@]}"; do
  case $s in
    2d) name=ref_2d_r0.005; dim=2; r=0.005; t=$T2D ;;
    3d) name=ref_3d_r0.0125; dim=3; r=0.0125; t=$T3D ;;
    *) echo "unknown scene $s" >&2; exit 2 ;;
  esac
  t0=$(awk "BEGIN{print $t/50}")
  echo "  set-up runs (to T0 = $t0 s, rep 0; subtracted from the CPU seconds); SPlisHSPlasH first"
  echo "  fills its boundary-sampling cache (rep -1, not counted), which every later run reads:"
  run_peer wcsph "$name" "$dim" "$r" "$t0" -1
  run_sphd "$name" "$dim" "$t0" 0
  run_peer wcsph "$name" "$dim" "$r" "$t0" 0
  [[ $DFSPH == 1 ]] && run_peer dfsph "$name" "$dim" "$r" "$t0" 0
  for ((k = 1; k <= REPS; k++)); do
    run_sphd "$name" "$dim" "$t" "$k"
    run_peer wcsph "$name" "$dim" "$r" "$t" "$k"
    [[ $DFSPH == 1 ]] && run_peer dfsph "$name" "$dim" "$r" "$t" "$k"
  done
done
echo "  uptime at the end: $(uptime)"

# The table: per scene and code, median (min-max) of the stepping seconds and ns/particle-step;
# the ratios peer / sphd of the medians, and their range over the back-to-back pairs.
python3 - "$OUT/runs.txt" "$T2D" "$T3D" <<'EOF'
import sys, statistics as st
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
T = {"ref_2d_r0.005": sys.argv[2], "ref_3d_r0.0125": sys.argv[3]}
by = {}
zero = {}
for code, scene, rep, fluid, steps, wall, ns, proc, load, cpu in rows:
    v = (int(fluid), int(steps), float(wall), float(ns), float(proc), float(load), float(cpu))
    if int(rep) < 0: continue
    if int(rep) == 0: zero[(scene, code)] = v
    else: by.setdefault((scene, code), {})[int(rep)] = v
def cpu_ns(scene, code, v):
    z = zero.get((scene, code))
    if not z or v[1] <= z[1]: return float("nan")
    return 1e9 * (v[6] - z[6]) / ((v[1] - z[1]) * v[0])
def med(v): return st.median(v)
def fmt(v, f="%.1f"): return (f % med(v)) + " (" + (f % min(v)) + "-" + (f % max(v)) + ")"
print()
print("| scene | T (s) | code | fluid | steps | ns / fluid particle-step (wall) | stepping s (time to solution) | process s | load 1-min | CPU ns / fluid particle-step | peer / sphd, ns (wall) | peer / sphd, CPU ns | peer / sphd, time to solution |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for scene in ["ref_2d_r0.005", "ref_3d_r0.0125"]:
    base = by.get((scene, "sphd"))
    for code in ["sphd", "wcsph", "dfsph"]:
        d = by.get((scene, code))
        if not d: continue
        reps = sorted(d)
        ns = [d[k][3] for k in reps]; wall = [d[k][2] for k in reps]; proc = [d[k][4] for k in reps]
        loads = [d[k][5] for k in reps]
        steps = [d[k][1] for k in reps]
        cns = [cpu_ns(scene, code, d[k]) for k in reps]
        rn = rt = rc = "-"
        if base and code != "sphd":
            bc = [cpu_ns(scene, "sphd", base[k]) for k in sorted(base)]
            pc = [k for k in reps if k in base]
            rcs = [cpu_ns(scene, code, d[k]) / cpu_ns(scene, "sphd", base[k]) for k in pc]
            rc = "%.2fx (%.2f-%.2f)" % (med(cns) / med(bc), min(rcs), max(rcs)) if pc else "-"
            pairs = [k for k in reps if k in base]
            if pairs:
                r_ns = [d[k][3] / base[k][3] for k in pairs]
                r_t = [d[k][2] / base[k][2] for k in pairs]
                rn = "%.2fx (%.2f-%.2f)" % (med([d[k][3] for k in reps]) / med([base[k][3] for k in base]), min(r_ns), max(r_ns))
                rt = "%.2fx (%.2f-%.2f)" % (med(wall) / med([base[k][2] for k in base]), min(r_t), max(r_t))
        name = {"sphd": "sphd", "wcsph": "SPlisHSPlasH WCSPH", "dfsph": "SPlisHSPlasH DFSPH"}[code]
        print("| %s | %s | %s | %d | %s | %s | %s | %s | %.1f-%.1f | %s | %s | %s | %s |" % (
            scene, T[scene], name, d[reps[0]][0], "%d-%d" % (min(steps), max(steps)) if min(steps) != max(steps) else str(steps[0]),
            fmt(ns), fmt(wall, "%.2f"), fmt(proc, "%.1f"), min(loads), max(loads), fmt(cns), rn, rc, rt))
EOF
