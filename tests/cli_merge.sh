#!/usr/bin/env bash
# `frame merge` end to end: on two simulated robots it prints one JSON object with every
# documented field and exits 0 (merged) or 3 (no overlap), consistently with its status;
# --out writes result.json (and merged.pcd) with no temporary left; bad input exits 2 with
# a message naming the file; --help documents the options. (Accuracy against the ground
# truth is tests/test_merge_sim's job.)
set -euo pipefail
FRAME=$1
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

"$FRAME" simulate --robots 2 --sensors vlp16,os1-64 --keyframes 60 --overlap 0.5 --seed 21 --quiet --out "$dir/sim" >/dev/null

set +e
"$FRAME" merge "$dir/sim/robot1" "$dir/sim/robot2" --out "$dir/out" >"$dir/result.json" 2>"$dir/err"
rc=$?
set -e
[ "$rc" -eq 0 ] || [ "$rc" -eq 3 ] || fail "frame merge exit $rc: $(cat "$dir/err")"
python3 - "$dir/result.json" "$rc" <<'PY'
import json, sys, math
r = json.load(open(sys.argv[1]))
for k in ["status", "T_own_peer", "match", "quality", "timing_ms", "points", "bytes"]:
    assert k in r, "missing " + k
for k in ["own_scan", "peer_scan", "descriptor_distance", "yaw_deg"]: assert k in r["match"], k
for k in ["fitness", "rmse_m", "inlier_ratio", "min_eigenvalue"]: assert k in r["quality"], k
for k in ["load", "descriptors", "query", "registration", "merge_total"]: assert k in r["timing_ms"], k
for k in ["own_map", "peer_map", "own_sphere", "peer_sphere"]: assert k in r["points"], k
for k in ["descriptors", "submap"]: assert k in r["bytes"], k
rc = int(sys.argv[2])
assert (r["status"] == "merged") == (rc == 0), (r["status"], rc)
T = r["T_own_peer"]
assert len(T) == 4 and all(len(row) == 4 for row in T)
print("status", r["status"], "merge_total_ms", r["timing_ms"]["merge_total"], r.get("reason", ""))
PY
[ -s "$dir/out/merged.pcd" ] || fail "--out did not write merged.pcd"
cmp -s <(python3 -m json.tool "$dir/out/result.json") <(python3 -m json.tool "$dir/result.json") || fail "result.json differs from stdout"
ls "$dir/out" | grep -q tmp && fail "a temporary file was left in --out"

# Bad input: exit 2 and a message that names the file.
mkdir -p "$dir/bad/velodyne"
printf '1 0 0 0 0 1 0 0 0 0 1\n' >"$dir/bad/poses.txt"
set +e
"$FRAME" merge "$dir/bad" "$dir/sim/robot2" >/dev/null 2>"$dir/err"
rc=$?
set -e
[ "$rc" -eq 2 ] || fail "bad poses.txt: exit $rc, expected 2"
grep -q "poses.txt:1" "$dir/err" || fail "message does not name poses.txt:1: $(cat "$dir/err")"
set +e
"$FRAME" merge "$dir/nope" "$dir/sim/robot2" >/dev/null 2>"$dir/err"; rc=$?
"$FRAME" merge "$dir/sim/robot1" "$dir/sim/robot2" --own-range 5:2 >/dev/null 2>>"$dir/err"; rc2=$?
set -e
[ "$rc" -eq 2 ] || fail "missing directory: exit $rc, expected 2"
[ "$rc2" -eq 2 ] || fail "bad range: exit $rc2, expected 2"
"$FRAME" merge --help | grep -q -- "--out" || fail "--help does not document --out"
echo "cli_merge: ok"
