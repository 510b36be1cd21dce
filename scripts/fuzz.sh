#!/usr/bin/env bash
# Builds the libFuzzer targets in ./build-fuzz (clang, -DFRAME_FUZZ=ON: only the fuzz
# targets and the sources they parse with, under ASan + UBSan) and runs each in turn from
# its seed corpus (tests/fuzz/corpus/<target>/), then prints, per target, the executions,
# the coverage (libFuzzer's final "cov:") and the crashes found.
#
#   scripts/fuzz.sh [--seconds N | --total S] [--targets a,b] [--build-only | --no-build]
#                   [--build-dir DIR] [--fresh]
#
#   --seconds N   run each target N seconds (default 300: the long run, on demand)
#   --total S     split S seconds evenly between the targets (the short run of the tests: 30)
#   --targets     a comma-separated subset (default: every target build-fuzz lists)
#   --build-only  build, do not run;  --no-build  run what is built (fails if it is not)
#   --fresh       start from the seed corpus alone (a temporary working corpus), so that a
#                 run does not depend on earlier ones; otherwise new inputs accumulate in
#                 BUILD_DIR/corpus/<target>/ between runs.
# Findings go to BUILD_DIR/artifacts/<target>/ (crash-*, leak-*, timeout-*, oom-*): rerun
# one with `BUILD_DIR/tests/fuzz/<target> <file>`, and once fixed (or to report it) add it
# to tests/fuzz/regressions/<target>/, which every run replays first. Exit 1 when a target crashed, did not
# run, or is missing.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build-fuzz"
seconds=300
total=0
targets=""
mode=run_and_build
fresh=0
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --total) total=$2; shift 2 ;;
    --targets) targets=$2; shift 2 ;;
    --build-only) mode=build_only; shift ;;
    --no-build) mode=run_only; shift ;;
    --build-dir) build=$2; shift 2 ;;
    --fresh) fresh=1; shift ;;
    -h|--help) sed -n '2,23p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "fuzz.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done

if [ "$mode" != run_only ]; then
  command -v clang++ >/dev/null || bash "$root/scripts/setup.sh"
  launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  t0=$(date +%s)
  CC=clang CXX=clang++ cmake -S "$root" -B "$build" -DFRAME_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo "${launcher[@]}" >/dev/null
  cmake --build "$build" -j"$(nproc)"
  echo "fuzz.sh: built $build in $(( $(date +%s) - t0 )) s"
  [ "$mode" = build_only ] && exit 0
fi

list="$build/fuzz_targets.txt"
if [ ! -f "$list" ]; then
  echo "fuzz.sh: FAIL: $list is missing: the fuzz targets were not built (run scripts/fuzz.sh --build-only, or scripts/test.sh)" >&2
  exit 1
fi
if [ -z "$targets" ]; then targets=$(grep -v '^$' "$list" | paste -sd, -); fi
IFS=, read -r -a names <<<"$targets"
if [ "$total" -gt 0 ]; then
  seconds=$(( total / ${#names[@]} ))
  [ "$seconds" -ge 2 ] || seconds=2
fi

work_root="$build/corpus"
if [ "$fresh" -eq 1 ]; then
  work_root=$(mktemp -d)
  trap 'rm -rf "$work_root"' EXIT
fi
status=0
rows=()
for t in "${names[@]}"; do
  bin="$build/tests/fuzz/$t"
  if [ ! -x "$bin" ]; then
    echo "fuzz.sh: FAIL: $bin is not built" >&2
    rows+=("$(printf '%-18s %12s %8s %8s %8s  %s' "$t" - - - - "NOT BUILT")"); status=1; continue
  fi
  # Every input a fuzzer once crashed on (tests/fuzz/regressions/<target>/) runs first,
  # once each: a fixed finding stays fixed, an open one fails every run, not one in ten.
  regress="$root/tests/fuzz/regressions/$t"
  if [ -d "$regress" ] && [ -n "$(ls -A "$regress")" ]; then
    set +e
    "$bin" "$regress"/* >"$build/$t.regressions.log" 2>&1
    rc=$?
    set -e
    if [ "$rc" -ne 0 ]; then
      echo "fuzz.sh: FAIL: $t crashes on a known finding in $regress (log $build/$t.regressions.log):" >&2
      grep -m4 -E 'Running: |ERROR: |SUMMARY: |runtime error|what\(\)' "$build/$t.regressions.log" >&2 || true
      rows+=("$(printf '%-18s %12s %8s %8s %8s  %s' "$t" - - - 1 "KNOWN FINDING NOT FIXED: $regress")")
      status=1
      continue
    fi
  fi
  seeds="$root/tests/fuzz/corpus/$t"
  # The config seeds come from config/ at each run, so that they never lag the live keys:
  # the examples whole, and defaults.yaml one top-level section a file (whole, it is longer
  # than -max_len and libFuzzer would only ever see its first part).
  if [ "$t" = fuzz_config ]; then
    seeds="$build/seeds/$t"
    rm -rf "$seeds"
    mkdir -p "$seeds"
    cp "$root"/config/examples/*.yaml "$seeds/"
    awk -v dir="$seeds" '/^[A-Za-z_]+:/ { n++ } n { print > (dir "/defaults-" n ".yaml") }' "$root/config/defaults.yaml"
  fi
  work="$work_root/$t"
  arts="$build/artifacts/$t"
  mkdir -p "$work" "$arts"
  before=$(find "$arts" -type f | wc -l)
  opts=(-max_total_time="$seconds" -print_final_stats=1 -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=512
        -max_len=4096 -artifact_prefix="$arts/")
  [ -f "$root/tests/fuzz/$t.dict" ] && opts+=(-dict="$root/tests/fuzz/$t.dict")
  dirs=("$work")
  [ -d "$seeds" ] && dirs+=("$seeds")
  log="$build/$t.log"
  set +e
  "$bin" "${opts[@]}" "${dirs[@]}" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | awk '{print $2}' | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | awk '{print $2}' | tail -1)
  ft=$(grep -o 'ft: [0-9]*' "$log" | awk '{print $2}' | tail -1)
  crashes=$(( $(find "$arts" -type f | wc -l) - before ))
  note=ok
  if [ "$rc" -ne 0 ] || [ "$crashes" -gt 0 ]; then
    note="CRASH (exit $rc): $(find "$arts" -type f -newer "$bin" | head -1); log $log"
    [ "$crashes" -gt 0 ] || crashes=1
    status=1
    grep -m3 -E 'ERROR: |SUMMARY: |runtime error' "$log" >&2 || true
  elif [ -z "$execs" ] || [ "$execs" -eq 0 ]; then
    note="DID NOT RUN (log $log)"; status=1
  fi
  rows+=("$(printf '%-18s %12s %8s %8s %8s  %s' "$t" "${execs:-0}" "${cov:-0}" "${ft:-0}" "$crashes" "$note")")
done
echo "fuzz.sh: $seconds s a target"
printf '%-18s %12s %8s %8s %8s  %s\n' target executions cov ft crashes result
printf '%s\n' "${rows[@]}"
exit $status
