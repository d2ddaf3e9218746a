#!/usr/bin/env bash
# Settle each shape's pour (the scene's steps, 1 thread) into a checkpoint, then time
# STEPS (default 10 000) steps from it, REPEAT (default 3) times, 1 thread; print one table
# row per shape: settle time, step time, contacts, ns per body-step and per contact-step.
# REUSE (default "0"): values of `[superquadric_solver] reuse` to run each superquadric
# shape with (each settles its own pour: a checkpoint keeps the solver parameters).
# SHAPES (default "sphere sq_sphere ellipsoid cube").
#   benches/shapes_world/run.sh [TSUBU_BINARY] [WORKDIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${1:-$here/../../target/release/tsubu}
work=${2:-$here/../../out/shapes_world}
steps=${STEPS:-10000}
repeat=${REPEAT:-3}
mkdir -p "$work"
echo "| shape | reuse | bodies | pair contacts | wall contacts | settle (s) | step time (s), $repeat runs of $steps steps | ns / body-step (best) | ns / contact-step (best) | reused | hash |"
echo "|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---|"
for shape in ${SHAPES:-sphere sq_sphere ellipsoid cube}; do
 reuses=${REUSE:-0}
 [ "$shape" = sphere ] && reuses=0
 for reuse in $reuses; do
  tag=$shape
  scene=$here/$shape.toml
  if [ "$reuse" != 0 ]; then
    tag=${shape}_reuse$reuse
    scene=$work/$tag.toml
    sed "s/^\[superquadric_solver\]$/[superquadric_solver]\nreuse = $reuse/" "$here/$shape.toml" > "$scene"
  fi
  ck=$work/$tag.settled.json
  if [ ! -f "$ck" ]; then
    "$bin" run "$scene" --quiet --threads 1 --checkpoint "$ck" --out "$work/$tag.settle" >/dev/null
  fi
  settle=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["step_time_s"])' "$work/$tag.settle/summary.json")
  times=()
  for _ in $(seq "$repeat"); do
    "$bin" run "$scene" --resume "$ck" --steps "$steps" --quiet --threads 1 --out "$work/$tag.timed" >/dev/null
    times+=("$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["step_time_s"])' "$work/$tag.timed/summary.json")")
  done
  python3 - "$work/$tag.timed/summary.json" "$shape" "$reuse" "$settle" "$steps" "${times[@]}" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); shape, reuse, settle = sys.argv[2], sys.argv[3], float(sys.argv[4])
steps = int(sys.argv[5]); t = [float(x) for x in sys.argv[6:]]
n = s["particles"]; c = s["contacts"]; w = s["wall_contacts"]
best = min(t)
h = s.get("state_hash", "")
print(f"| {shape} | {reuse} | {n} | {c} | {w} | {settle:.1f} | {', '.join(f'{x:.3f}' for x in t)} | "
      f"{best / steps / n * 1e9:.0f} | {best / steps / (c + w) * 1e9:.0f} | {s.get('sq_reused', 0)} | {h} |")
PY
 done
done
