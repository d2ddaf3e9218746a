#!/usr/bin/env bash
# Install OpenFOAM v1912 (install.sh), build the tsubu staticlib and the tsubuFoam solver, run
# the three cases and check their numbers.
#
#   examples-c/openfoam/run.sh [CASE...]          (default: ergun settling fluidbed)
#
# Environment (all optional):
#   TSUBU_FFI_LIB        a built libtsubu_ffi.a to link (default: cargo build -p tsubu-ffi --release)
#   TSUBU_OPENFOAM_OUT   where the solver binary and the case runs go (default: target/openfoam)
#   TSUBU_OPENFOAM_SRC_DIR  install.sh's directory (default: $HOME/.cache/tsubu-openfoam)
#   TSUBU_OPENFOAM_NP    ranks of the parallel settling run (default 2; 0 or 1: none)
#
# Prints each case's measured values with PASS/FAIL and the time of every stage; exit status
# non-zero when a stage or a check fails.
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
OUT=${TSUBU_OPENFOAM_OUT:-$ROOT/target/openfoam}
case "$OUT" in /*) ;; *) OUT="$ROOT/$OUT" ;; esac
CASES=("$@")
[ ${#CASES[@]} -gt 0 ] || CASES=(ergun settling fluidbed)

say() { printf 'openfoam/run: %s\n' "$*"; }
T0=$(date +%s)
stage_start() { STAGE="$1"; TS=$(date +%s); say "$STAGE ..."; }
stage_end() { say "$STAGE: $(( $(date +%s) - TS )) s"; }

# 1. OpenFOAM (idempotent), then its environment (sourced before any `set -e`: the bashrc is
#    not written for it).
mkdir -p "$OUT/bin" "$OUT/cases"
stage_start "install OpenFOAM"
"$HERE/install.sh" ${TSUBU_OPENFOAM_SRC_DIR:+"$TSUBU_OPENFOAM_SRC_DIR"} >"$OUT/install.log" 2>&1 \
  || { cat "$OUT/install.log" >&2; say "install.sh failed"; exit 1; }
ENV_SH=${TSUBU_OPENFOAM_SRC_DIR:-$HOME/.cache/tsubu-openfoam}/env.sh
set +eu
# shellcheck disable=SC1090
source "$ENV_SH" >/dev/null 2>&1
set -eo pipefail
command -v wmake >/dev/null || { say "wmake not on PATH after sourcing $ENV_SH"; exit 1; }
command -v blockMesh >/dev/null || { say "blockMesh not on PATH"; exit 1; }
stage_end

# 2. The tsubu staticlib.
stage_start "tsubu staticlib"
if [ -n "${TSUBU_FFI_LIB:-}" ]; then
  LIB=$TSUBU_FFI_LIB
else
  (cd "$ROOT" && cargo build -q -p tsubu-ffi --release)
  LIB=${CARGO_TARGET_DIR:-$ROOT/target}/release/libtsubu_ffi.a
  case "$LIB" in /*) ;; *) LIB="$ROOT/$LIB" ;; esac
fi
[ -f "$LIB" ] || { say "no staticlib at $LIB"; exit 1; }
say "linking $LIB"
stage_end

# 3. The solver (wmake; the binary is relinked every time so that it has this staticlib) and
#    the checker.
stage_start "build tsubuFoam (wmake)"
export TSUBU_ROOT="$ROOT" TSUBU_LIB="$LIB" TSUBU_FOAM_BIN="$OUT/bin"
rm -f "$OUT/bin/tsubuFoam"
(cd "$HERE/tsubuFoam" && wmake >"$OUT/wmake.log" 2>&1) \
  || { tail -40 "$OUT/wmake.log" >&2; say "wmake failed; see $OUT/wmake.log"; exit 1; }
[ -x "$OUT/bin/tsubuFoam" ] || { say "wmake made no $OUT/bin/tsubuFoam"; exit 1; }
g++ -std=c++17 -O2 -Wall -Wextra -Werror "$HERE/check.cpp" -o "$OUT/bin/check"
stage_end

# 4. The cases: a fresh copy each, mesh, solve, (VTK), check.
FAILED=()
run_case() {
  local name=$1 dir="$OUT/cases/$1"
  stage_start "case $name"
  rm -rf "$dir"
  cp -r "$HERE/cases/$name" "$dir"
  (cd "$dir" && blockMesh >log.blockMesh 2>&1) || { say "$name: blockMesh failed"; FAILED+=("$name"); return; }
  if ! (cd "$dir" && "$OUT/bin/tsubuFoam" >log.tsubuFoam 2>&1); then
    tail -30 "$dir/log.tsubuFoam" >&2
    say "$name: tsubuFoam failed; see $dir/log.tsubuFoam"
    FAILED+=("$name")
    return
  fi
  if [ "$name" = fluidbed ]; then
    (cd "$dir" && foamToVTK >log.foamToVTK 2>&1) || { say "$name: foamToVTK failed"; FAILED+=("$name"); return; }
  fi
  "$OUT/bin/check" "$name" "$dir" || FAILED+=("$name")
  stage_end
}
for c in "${CASES[@]}"; do
  [ -d "$HERE/cases/$c" ] || { say "no case $c"; FAILED+=("$c"); continue; }
  run_case "$c"
done

# 5. The settling case on N MPI ranks (replicated DEM; the sphere crosses the processor
#    boundary at z = 50 mm): the same checks, and the same settling speed as the serial run.
NP=${TSUBU_OPENFOAM_NP:-2}
if [ "$NP" -gt 1 ] && [ -d "$OUT/cases/settling" ]; then
  stage_start "settling on $NP ranks (mpirun -np $NP tsubuFoam -parallel)"
  dir="$OUT/cases/settling_np$NP"
  rm -rf "$dir"
  cp -r "$HERE/cases/settling" "$dir"
  sed "s/numberOfSubdomains *[0-9]*;/numberOfSubdomains $NP;/; s/n (1 1 2);/n (1 1 $NP);/" \
    "$HERE/cases/fluidbed/system/decomposeParDict" >"$dir/system/decomposeParDict"
  if (cd "$dir" && blockMesh >log.blockMesh 2>&1 && decomposePar >log.decomposePar 2>&1 \
      && mpirun --allow-run-as-root --oversubscribe -np "$NP" \
           "$OUT/bin/tsubuFoam" -parallel >log.tsubuFoam 2>&1); then
    "$OUT/bin/check" settling "$dir" || FAILED+=("settling_np$NP")
    ser=$(tail -1 "$OUT/cases/settling/postProcessing/tsubu/particles.dat" | awk '{print $5}')
    par=$(tail -1 "$dir/postProcessing/tsubu/particles.dat" | awk '{print $5}')
    if awk -v a="$ser" -v b="$par" 'BEGIN { d = (a - b) / a; exit !(d < 1e-9 && d > -1e-9) }'; then
      echo "  PASS: final velocity on $NP ranks $par m/s = serial $ser m/s (1e-9)"
    else
      echo "  FAIL: final velocity on $NP ranks $par m/s, serial $ser m/s"
      FAILED+=("settling_np$NP")
    fi
  else
    tail -30 "$dir/log.tsubuFoam" >&2 || true
    say "parallel run failed; see $dir"
    FAILED+=("settling_np$NP")
  fi
  stage_end
fi

say "total $(( $(date +%s) - T0 )) s"
if [ ${#FAILED[@]} -gt 0 ]; then
  say "FAILED: ${FAILED[*]}"
  exit 1
fi
say "all cases PASS (${CASES[*]})"
