#!/bin/bash
# Side-by-side campaign of the session-7 pair pass (blocks + spill slots, Morton order, history
# carried in place) against the previous engine (commit 534cbd3), and LIGGGHTS at 50 000.
# Usage: benches/perf_spill/campaign.sh NEW_BED_BENCH OLD_BED_BENCH  (bench binaries of
# `cargo bench --bench bed --no-run`, built at the two commits). Prints one line per run.
set -u
NEW=$1; OLD=$2
cd "$(dirname "$0")/../.."
run() { # label bin env...
  local label=$1 bin=$2; shift 2
  env "$@" "$bin" --bench 2>&1 | grep -E "^(tsubu|liggghts|ratio|tsubu-stages)" | sed "s/^/$label /"
}
date -u
uptime
for rep in 1 2; do
  run old "$OLD" TSUBU_BENCH_N=10000 TSUBU_BENCH_THREADS=1,2 TSUBU_BENCH_STEPS=2000
  run new "$NEW" TSUBU_BENCH_N=10000 TSUBU_BENCH_THREADS=1,2 TSUBU_BENCH_STEPS=2000
done
run new "$NEW" TSUBU_BENCH_N=10000 TSUBU_BENCH_THREADS=1 TSUBU_BENCH_STEPS=2000 TSUBU_BENCH_STAGES=1
run old "$OLD" TSUBU_BENCH_N=50000 TSUBU_BENCH_THREADS=1,2
run new "$NEW" TSUBU_BENCH_N=50000 TSUBU_BENCH_THREADS=1,2 TSUBU_BENCH_LIGGGHTS=1
run old "$OLD" TSUBU_BENCH_N=200000 TSUBU_BENCH_THREADS=1 TSUBU_BENCH_STEPS=600
run new "$NEW" TSUBU_BENCH_N=200000 TSUBU_BENCH_THREADS=1 TSUBU_BENCH_STEPS=600
run old "$OLD" TSUBU_BENCH_SCENE=pour TSUBU_BENCH_N=10000 TSUBU_BENCH_THREADS=1
run new "$NEW" TSUBU_BENCH_SCENE=pour TSUBU_BENCH_N=10000 TSUBU_BENCH_THREADS=1
run old "$OLD" TSUBU_BENCH_N=1000000 TSUBU_BENCH_THREADS=1
run new "$NEW" TSUBU_BENCH_N=1000000 TSUBU_BENCH_THREADS=1
date -u
