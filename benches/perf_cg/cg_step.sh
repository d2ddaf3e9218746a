#!/bin/bash
# Deterministic cost proxies of one bed step, for A/B comparisons on a noisy host.
#
#   benches/perf_cg/cg_step.sh BED_BENCH_BINARY [N] [STEPS]
#
# Runs the `bed` bench binary (`cargo bench --bench bed --no-run`) under cachegrind twice, with
# 1 and with STEPS timed steps (1 thread; both runs load the cached bed and warm up alike), and
# prints the difference per particle-step: instructions, D1 misses and L2 misses. The cache
# model is this machine's L1d (48 KiB, 12-way) and, as cachegrind's last level, its 2 MiB L2,
# so "L2 misses" are the loads and stores that go to the L3 or memory. Cachegrind models no
# hardware prefetcher: sequential streams count as misses that the CPU mostly hides, random
# accesses as misses it does not. Needs valgrind (no AVX-512 support: use a portable build).
set -eu
B=$1; N=${2:-10000}; S=${3:-300}
T=$(mktemp -d)
run() { # steps -> "Ir D1 L2" of the whole process
  TSUBU_BENCH_N=$N TSUBU_BENCH_THREADS=1 TSUBU_BENCH_STEPS=$1 valgrind --tool=cachegrind \
    --cache-sim=yes --D1=49152,12,64 --LL=2097152,16,64 --cachegrind-out-file="$T/cg.$1" \
    "$B" --bench > "$T/log.$1" 2>&1
  awk '/I +refs:/{gsub(",","",$4); i=$4} /D1 +misses:/{gsub(",","",$4); d=$4}
       /LL misses:/{gsub(",","",$4); l=$4} END{print i, d, l}' "$T/log.$1"
}
run 1 > "$T/a" & run "$S" > "$T/b"; wait
read -r i1 d1 l1 < "$T/a"; read -r i2 d2 l2 < "$T/b"
awk -v n="$N" -v s="$S" -v i1="$i1" -v i2="$i2" -v d1="$d1" -v d2="$d2" -v l1="$l1" -v l2="$l2" \
  'BEGIN{ps = n * (s - 1); printf "bin=%s N=%d steps=%d per particle-step: instructions=%.1f D1_misses=%.2f L2_misses=%.2f\n", "'"$(basename "$B")"'", n, s, (i2-i1)/ps, (d2-d1)/ps, (l2-l1)/ps}'
rm -rf "$T"
