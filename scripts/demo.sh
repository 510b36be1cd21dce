#!/usr/bin/env bash
# FRAME demo: three simulated robots (different LiDARs), three framed daemons on loopback
# DDS (two Fast DDS, one Cyclone DDS), the merges shown as they happen, then the merged
# map and a top-down PNG of the maps before | after the merge.
#
#   scripts/demo.sh [OUT_DIR]        (default: ./frame-demo)
#
# Environment: BUILD (build dir, default ./build; built if frame/framed are missing),
# DOMAIN (DDS domain id, default random in 150..229), KEYFRAMES (per robot, default 120),
# RATE (replay keyframes/s, default 10), SEED (default 13), TIMEOUT (s, default 240).
# Needs nothing outside the repository (no ../shared). Every DDS participant it starts is
# bound to loopback (interfaces: [lo]).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
OUT=$(mkdir -p "${1:-frame-demo}" && cd "${1:-frame-demo}" && pwd)
BUILD=${BUILD:-$ROOT/build}
DOMAIN=${DOMAIN:-$((150 + RANDOM % 80))}
KEYFRAMES=${KEYFRAMES:-120}
RATE=${RATE:-10}
SEED=${SEED:-13}
TIMEOUT=${TIMEOUT:-240}
ROBOTS=(robot1 robot2 robot3)
VENDORS=(fastdds fastdds cyclonedds)

say() { printf '\033[1m== %s\033[0m\n' "$*"; }

bash "$ROOT/scripts/setup.sh"   # installs the Debian packages that are missing (a no-op otherwise)
if [ ! -x "$BUILD/daemon/framed" ] || [ ! -x "$BUILD/daemon/frame" ]; then
  say "building frame and framed in $BUILD"
  cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$BUILD" --target frame framed -j"$(nproc)"
fi
FRAME="$BUILD/daemon/frame"
FRAMED="$BUILD/daemon/framed"

say "simulating ${#ROBOTS[@]} robots ($KEYFRAMES keyframes each; vlp16, os1-64, vlp16-hires) -> $OUT/sim"
rm -rf "$OUT/sim" "$OUT/state" "$OUT/logs"
mkdir -p "$OUT/logs" "$OUT/state" "$OUT/config"
SENSORS=(vlp16 os1-64 vlp16-hires)
"$FRAME" simulate --out "$OUT/sim" --robots 3 --keyframes "$KEYFRAMES" --seed "$SEED" --overlap 0.4 \
  --sensors "$(IFS=,; echo "${SENSORS[*]}")" --quiet &
sim_pid=$!
sim_start=$(date +%s)
# Progress while it raycasts: the scans written so far.
while kill -0 "$sim_pid" 2>/dev/null; do
  sleep 2
  n=$(find "$OUT/sim" -name '*.bin' 2>/dev/null | wc -l)
  echo "  simulating: $n / $((3 * KEYFRAMES)) scans written ($(( $(date +%s) - sim_start )) s)"
done
wait "$sim_pid" || { say "frame simulate failed"; exit 1; }

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT INT TERM

say "starting three framed on loopback, DDS domain $DOMAIN"
for i in 0 1 2; do
  r=${ROBOTS[$i]}
  cat > "$OUT/config/$r.yaml" <<EOF
robot_id: $r
state_dir: $OUT/state/$r
network: {backend: ${VENDORS[$i]}, domain_id: $DOMAIN, interfaces: [lo]}
input: {source: replay, sequence: $OUT/sim/$r, rate_hz: $RATE}
daemon: {min_keyframes: 30, remerge_growth: 0.5}
EOF
  "$FRAMED" --config "$OUT/config/$r.yaml" > "$OUT/logs/$r.log" 2>&1 &
  pids+=($!)
  echo "  $r: ${VENDORS[$i]}, pid ${pids[-1]}, log $OUT/logs/$r.log"
done

# Progress: the daemons' own log lines about discovery and merges, as they happen.
logs=(); for r in "${ROBOTS[@]}"; do logs+=("$OUT/logs/$r.log"); done
# Its own process group, so that the whole pipeline is stopped at once (idle daemons write no
# line that would end tail and grep by SIGPIPE).
setsid bash -c 'tail -q -n +1 -F --pid="$0" "${@}" 2>/dev/null |
  grep --line-buffered -E "discovered peer|merge with .* queued|T12 |composed |no overlap|lost|collision|error" |
  sed -u -E "s/^\[[0-9-]+ ([0-9:.]+)\] /\1 /"' "$$" "${logs[@]}" &
tail_pid=$!

# Done when every robot has a T12 (merged or composed) for both of its peers, its replay is
# over (no keyframe can trigger a re-merge) and every merge it queued has ended (a T12, a
# "no overlap" line, or given up for a likelier attempt, which is queued again and counted
# again): not while re-merges are still running.
have_all() {
  for r in "${ROBOTS[@]}"; do
    log="$OUT/logs/$r.log"
    n=$(grep -oE "(T12|composed) $r <- robot[0-9]+" "$log" 2>/dev/null | awk '{print $NF}' | sort -u | wc -l)
    [ "$n" -ge 2 ] || return 1
    grep -q "replay done" "$log" || return 1
    queued=$(grep -cE "merge with .* queued" "$log")
    ended=$(grep -cE "T12 $r <- |no overlap with |merge with .* given up" "$log")
    [ "$ended" -ge "$queued" ] || return 1
  done
}
start=$(date +%s)
until have_all; do
  if [ $(( $(date +%s) - start )) -ge "$TIMEOUT" ]; then
    kill -- -"$tail_pid" 2>/dev/null || true
    say "timeout after ${TIMEOUT}s: not every robot merged with every peer (see $OUT/logs)"
    break
  fi
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null || { say "a daemon exited early (see $OUT/logs)"; exit 1; }; done
  sleep 1
done
sleep 1
kill -- -"$tail_pid" 2>/dev/null || true
wait "$tail_pid" 2>/dev/null || true
say "merges done in $(( $(date +%s) - start )) s"

say "frame peers / frame results (read over DDS as one more participant)"
"$FRAME" peers --domain "$DOMAIN" --wait 2
"$FRAME" results --domain "$DOMAIN" --wait 2

say "exporting the merged map"
labels=(); for i in 0 1 2; do labels+=(--label "${ROBOTS[$i]}=${SENSORS[$i]}, ${VENDORS[$i]}"); done
"$FRAME" export "$OUT/merged.pcd" --domain "$DOMAIN" --wait 3 --frame robot1 --png "$OUT/maps_before_after.png" "${labels[@]}"

say "ground truth (the simulator's) for comparison: $OUT/sim/ground_truth.yaml"
say "stopping the daemons (SIGTERM)"
cleanup
pids=()
trap - EXIT
say "done: $OUT/merged.pcd, $OUT/maps_before_after.png (left: each map in its own frame; middle: merged; right: the overlap zoomed in, a horizontal slice)"
