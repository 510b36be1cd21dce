#!/usr/bin/env bash
# ctest: a stop that cannot finish is a forced stop, and says so with its exit code.
# framed's persist thread is made to hang: its next results.json write opens a FIFO (the
# temporary file's name, results.json.tmp.<pid>) that nobody reads. SIGTERM then cannot
# join that thread; the guard ends the process after its grace time with exit 4
# (frame::kExitForcedStop), never 0. A clean stop of the same daemon exits 0.
set -euo pipefail
framed="$1"
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
cat > "$dir/r.yaml" <<YAML
robot_id: stuck
state_dir: $dir/state
network: {backend: inproc}
YAML

# A clean stop first: exit 0.
"$framed" --config "$dir/r.yaml" > "$dir/clean.log" 2>&1 &
pid=$!
sleep 1.5
kill -TERM "$pid"
set +e; wait "$pid"; rc=$?; set -e
[ "$rc" -eq 0 ] || { cat "$dir/clean.log"; echo "FAIL: a clean stop exited $rc, not 0"; exit 1; }

# Now with the persist thread stuck.
rm -rf "$dir/state"
"$framed" --config "$dir/r.yaml" > "$dir/stuck.log" 2>&1 &
pid=$!
for _ in $(seq 50); do [ -d "$dir/state" ] && break; sleep 0.1; done
mkfifo "$dir/state/results.json.tmp.$pid"
sleep 3  # the next persist (every 2 s) blocks in open() on the FIFO
start=$(date +%s%N)
kill -TERM "$pid"
set +e; timeout 20 tail --pid="$pid" -f /dev/null; wait "$pid"; rc=$?; set -e
took=$(awk -v a="$start" -v b="$(date +%s%N)" 'BEGIN { printf "%.1f", (b - a) / 1e9 }')
cat "$dir/stuck.log" | tail -3
# Unblock anything still holding the FIFO before the trap removes the directory.
timeout 1 cat "$dir/state/results.json.tmp.$pid" > /dev/null 2>&1 || true
[ "$rc" -eq 4 ] || { echo "FAIL: a forced stop exited $rc, not 4"; exit 1; }
grep -q "forced stop" "$dir/stuck.log" || { echo "FAIL: the log does not say it was a forced stop"; exit 1; }
echo "OK: clean stop exit 0; forced stop exit 4 after ${took} s"
