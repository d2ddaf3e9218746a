#!/bin/bash
# Run a long scene in parts with checkpoints, so that it can be stopped and continued, and join
# the parts' output (scripts/join_runs.py).
#
#   scripts/run_in_parts.sh SCENE OUT PARTS STEPS_PER_PART [THREADS]
#
# Part k writes OUT/part<k>/ (VTK, series.csv, bed.csv, summary.json, ck.bin: the checkpoint
# the next part resumes from) and OUT/part<k>.time (/usr/bin/time -v). A part whose `done`
# marker exists is skipped, so rerunning the command continues an interrupted run from the last
# finished part. OUT/progress logs each part's end; OUT/joined/ is the joined output.
# Uses ./target/release/tsubu (cargo build --release first), or $TSUBU.
set -euo pipefail
scene=$1; out=$2; parts=$3; steps=$4; threads=${5:-1}
bin=${TSUBU:-./target/release/tsubu}
mkdir -p "$out"
start=$(date +%s)
prev=""
dirs=()
for k in $(seq 1 "$parts"); do
  d=$out/part$k
  dirs+=("$d")
  if [ -f "$d/done" ]; then prev=$d/ck.bin; continue; fi
  resume=()
  if [ -n "$prev" ]; then resume=(--resume "$prev"); fi
  /usr/bin/time -v "$bin" run "$scene" --out "$d" --steps "$steps" --threads "$threads" --quiet \
    "${resume[@]}" --checkpoint "$d/ck.bin" 2> "$d.time"
  touch "$d/done"
  echo "part $k done at $(( $(date +%s) - start )) s" >> "$out/progress"
  prev=$d/ck.bin
done
python3 "$(dirname "$0")/join_runs.py" "$out/joined" "${dirs[@]}"
