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
# The decision says why: accepted exactly when merged, every check with value and limit.
d = r["decision"]
assert (d["outcome"] == "accepted") == (r["status"] == "merged"), (d["outcome"], r["status"])
for c in d["checks"]:
    for k in ["check", "value", "limit", "bound", "passed", "waiver", "margin"]: assert k in c, k
if r["status"] == "merged":
    assert len(d["checks"]) == 5 and d["supporters"] and not d["supporters"][0]["confirmation"], d
T = r["T_own_peer"]
assert len(T) == 4 and all(len(row) == 4 for row in T)
print("status", r["status"], "merge_total_ms", r["timing_ms"]["merge_total"], r.get("reason", ""))
PY
[ -s "$dir/out/merged.pcd" ] || fail "--out did not write merged.pcd"
cmp -s <(python3 -m json.tool "$dir/out/result.json") <(python3 -m json.tool "$dir/result.json") || fail "result.json differs from stdout"
ls "$dir/out" | grep -q tmp && fail "a temporary file was left in --out"
# merged.pcd holds the own map, and the peer's too when merged, and reads back.
python3 - "$dir/out/merged.pcd" "$dir/result.json" <<'PY' || fail "merged.pcd does not hold the maps of result.json"
import json, sys
data = open(sys.argv[1], "rb").read()
r = json.load(open(sys.argv[2]))
n = r["points"]["own_map"] + (r["points"]["peer_map"] if r["status"] == "merged" else 0)
head = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH %d\nHEIGHT 1\n" % n
assert head in data and b"POINTS %d\nDATA binary\n" % n in data, data[:200]
assert len(data) - data.index(b"DATA binary\n") - len(b"DATA binary\n") == 12 * n
PY
# `frame` loads no PCL library (it writes its PCD itself: core/io/pcd_writer.hpp): PCL's io
# library pulls some 70 others into every command's process start.
if command -v readelf >/dev/null; then
  readelf -d "$FRAME" | grep NEEDED | grep -qi "libpcl" && fail "frame needs a PCL library at run time: $(readelf -d "$FRAME" | grep -i libpcl)"
  # Nor a DDS vendor's (Fast DDS, Cyclone, BIND_NOW): the swarm commands run in frame-net
  # (daemon/network_program.hpp).
  readelf -d "$FRAME" | grep NEEDED | grep -Eqi "libfastrtps|libfastcdr|libddsc" &&
    fail "frame needs a DDS library at run time: $(readelf -d "$FRAME" | grep -Ei "libfastrtps|libfastcdr|libddsc")"
fi
# A swarm command is frame-net's: the same help through frame, and without frame-net (a
# frame copied alone) a clear error and exit 1, while the offline commands still run.
"$FRAME" peers --help | grep -q -- "--domain" || fail "frame peers --help does not show peers' options"
mkdir "$dir/alone" && cp "$FRAME" "$dir/alone/frame"
set +e
"$dir/alone/frame" peers --wait 0.1 >/dev/null 2>"$dir/err"
rc=$?
set -e
[ "$rc" -eq 1 ] || fail "frame peers without frame-net: exit $rc, expected 1"
grep -q "frame peers: error: .*frame-net.*$dir/alone/frame-net" "$dir/err" || fail "frame peers without frame-net: $(cat "$dir/err")"
"$dir/alone/frame" merge --help >/dev/null || fail "frame merge --help needs frame-net"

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

# ---- files, exit codes: a sequence that yields no usable point is bad input (2), never
# "no overlap" (3) or an empty success (0); every message names the file.
FRAMED="$(dirname "$FRAME")/framed"
"$FRAME" --help | grep -q "2 bad input or config, 3 no overlap" || fail "frame --help does not list the exit codes"
if [ -x "$FRAMED" ]; then
  "$FRAMED" --help | grep -q "4 forced stop" || fail "framed --help does not list the exit codes"
fi
identity='1 0 0 0 0 1 0 0 0 0 1 0'
# bad_seq NAME FORMAT: a 3-scan sequence in $dir/NAME (velodyne/*.bin or scans/*.pcd).
bad_seq() {
  local d="$dir/$1"
  rm -rf "$d"; mkdir -p "$d/velodyne" "$d/scans"
  for k in 0 1 2; do echo "$identity"; done >"$d/poses.txt"
}
expect_exit() {  # expect_exit CODE PATTERN LABEL -- command...
  local want=$1 pattern=$2 label=$3; shift 4
  set +e; "$@" >"$dir/out.txt" 2>"$dir/err"; local got=$?; set -e
  [ "$got" -eq "$want" ] || fail "$label: exit $got, expected $want: $(tail -3 "$dir/err")"
  grep -q -- "$pattern" "$dir/err" || fail "$label: stderr does not say \"$pattern\": $(tail -3 "$dir/err")"
}
# The same command on a good sequence succeeds (so that the exit-2 checks below can fail).
"$FRAME" describe "$dir/sim/robot1" --range 0:5 >"$dir/describe.json" || fail "describe of a good sequence failed"
python3 -c "import json,sys; assert len(json.load(open(sys.argv[1]))['keyframes']) == 5" "$dir/describe.json" ||
  fail "describe of 5 good scans did not print 5 keyframes"
# All-NaN, all-Inf and empty .bin scans.
bad_seq nan
for k in 0 1 2; do python3 -c "import struct,sys; sys.stdout.buffer.write(struct.pack('<400f', *([float('nan')]*400)))" >"$dir/nan/velodyne/00000$k.bin"; done
bad_seq inf
for k in 0 1 2; do python3 -c "import struct,sys; sys.stdout.buffer.write(struct.pack('<400f', *([float('inf'), float('-inf'), 1, 0]*100)))" >"$dir/inf/velodyne/00000$k.bin"; done
bad_seq empty
for k in 0 1 2; do : >"$dir/empty/velodyne/00000$k.bin"; done
for s in nan inf empty; do
  expect_exit 2 "$dir/$s: no usable scan" "merge of an all-$s sequence" -- "$FRAME" merge "$dir/$s" "$dir/$s"
  grep -q "000000.bin: no usable point" "$dir/err" || fail "all-$s: the scan file is not named: $(tail -2 "$dir/err")"
  expect_exit 2 "$dir/$s: no usable scan" "describe of an all-$s sequence" -- "$FRAME" describe "$dir/$s"
  grep -q keyframes "$dir/out.txt" && fail "describe of an all-$s sequence printed a descriptor set"
done
# The two sides load at once: a bad peer beside a good own is still bad input naming the
# peer, and with both bad the error is own's, as when they loaded one after the other.
expect_exit 2 "$dir/nan: no usable scan" "merge of a good own and an all-nan peer" -- "$FRAME" merge "$dir/sim/robot1" "$dir/nan"
expect_exit 2 "$dir/inf: no usable scan" "merge of an all-inf own and an all-nan peer" -- "$FRAME" merge "$dir/inf" "$dir/nan"
grep -q "$dir/nan: no usable" "$dir/err" && fail "both sides bad: the peer's error, not own's: $(tail -2 "$dir/err")"
# A PCD without x/y/z.
bad_seq noxyz
for k in 0 1 2; do
  printf 'VERSION 0.7\nFIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n' >"$dir/noxyz/scans/00000$k.pcd"
done
expect_exit 2 "scans/000000.pcd: no x, y and z" "merge of PCDs without x y z" -- "$FRAME" merge "$dir/noxyz" "$dir/noxyz"
# The issue's crash: POINTS 2000000000 in a 1 kB PCD. Fails at once, in bounded memory
# (a 4 GiB address-space cap: the old reader needed 23.7 GB), naming the file.
bad_seq huge
for k in 0 1 2; do
  { printf 'VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2000000000\nHEIGHT 1\nPOINTS 2000000000\nDATA binary\n'
    head -c 900 /dev/urandom; } >"$dir/huge/scans/00000$k.pcd"
done
t0=$(date +%s%N)
expect_exit 2 "scans/000000.pcd: truncated" "merge of a lying PCD header" -- bash -c 'ulimit -v 4194304; exec "$@"' _ "$FRAME" merge "$dir/huge" "$dir/huge"
ms=$(( ($(date +%s%N) - t0) / 1000000 ))
[ "$ms" -lt 5000 ] || fail "a lying PCD header took $ms ms to reject"
expect_exit 2 "no usable scan" "describe of a lying PCD header" -- bash -c 'ulimit -v 4194304; exec "$@"' _ "$FRAME" describe "$dir/huge"
# A truncated PLY.
bad_seq ply
for k in 0 1 2; do
  { printf 'ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\nproperty float z\nend_header\n'
    head -c 600 /dev/zero; } >"$dir/ply/scans/00000$k.ply"
done
expect_exit 2 "scans/000000.ply: truncated" "merge of truncated PLYs" -- "$FRAME" merge "$dir/ply" "$dir/ply"
# A pose with a 1e30 translation.
bad_seq far
cp "$dir/sim/robot1/velodyne/000000.bin" "$dir/far/velodyne/000000.bin"
cp "$dir/sim/robot1/velodyne/000001.bin" "$dir/far/velodyne/000001.bin"
cp "$dir/sim/robot1/velodyne/000002.bin" "$dir/far/velodyne/000002.bin"
printf '%s\n1 0 0 1e30 0 1 0 0 0 0 1 0\n%s\n' "$identity" "$identity" >"$dir/far/poses.txt"
expect_exit 2 "poses.txt:2: .*translation" "merge with a 1e30 pose" -- "$FRAME" merge "$dir/far" "$dir/sim/robot2"
echo "cli_merge: ok"
