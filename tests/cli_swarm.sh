#!/usr/bin/env bash
# The swarm commands of `frame` against live participants on loopback:
#   frame echo on both vendors (JSON lines: summaries, the 4x4 transform), --count/--timeout;
#   frame results --json (4x4); frame export --frame robot9 (exit 2 at once, naming it);
#   a partial export (exit non-zero and a warning; 0 with --allow-partial; --json says who);
#   config errors that name the file and the key (framed --check-config, framed at start, frame).
#   claim_domains 3 -- cli_swarm.sh FRAME FRAMED MONITORING_PEER SOURCE_DIR
set -uo pipefail
FRAME=$1 FRAMED=$2 PEER=$3 SRC=$4
dir=$(mktemp -d); pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done; wait 2>/dev/null; rm -rf "$dir"; }
trap cleanup EXIT
fail() { echo "FAIL: $*"; exit 1; }
# One domain for each vendor's echo and one for the export, each this test's alone: ctest
# runs this under tests/claim_domains, which holds them while the test lives.
read -r D_fastdds D_cyclonedds D _ <<< "${FRAME_TEST_DOMAINS:-}"
[ -n "${D:-}" ] || fail "FRAME_TEST_DOMAINS holds no 3 domains: run under claim_domains 3 -- (ctest does)"

# --- config errors name the file and the key ---------------------------------------------
printf 'robot_id: r1\nnetwork: {interfaces: [nosuch0]}\n' > "$dir/bad_if.yaml"
"$FRAMED" --config "$dir/bad_if.yaml" --check-config > /dev/null 2> "$dir/err"; rc=$?
[ $rc -eq 2 ] || fail "--check-config of a bad interface exits $rc, not 2"
grep -q "bad_if.yaml: network.interfaces: interface 'nosuch0'" "$dir/err" || fail "bad interface: $(cat "$dir/err")"
"$FRAMED" --config "$SRC/config/examples/robot1.yaml" --run-for 1 > /dev/null 2> "$dir/err"; rc=$?
[ $rc -eq 2 ] || fail "the shipped example without /data/robot1 exits $rc, not 2"
grep -q "examples/robot1.yaml: input.sequence: /data/robot1" "$dir/err" || fail "missing sequence: $(cat "$dir/err")"
"$FRAME" peers --config "$dir/bad_if.yaml" --wait 0.1 > /dev/null 2> "$dir/err"; rc=$?
[ $rc -eq 2 ] && grep -q "network.interfaces" "$dir/err" || fail "frame peers with a bad interface: exit $rc, $(cat "$dir/err")"
"$FRAME" echo nosuch --timeout 1 > /dev/null 2> "$dir/err"; rc=$?
[ $rc -eq 2 ] || fail "frame echo of an unknown topic exits $rc"
"$FRAME" export --help | grep -q "Exit codes: 0 ok" || fail "export --help lists no exit codes"
echo "ok: config errors name file and key, exit 2"

# --- echo, both vendors --------------------------------------------------------------------
for v in fastdds cyclonedds; do
  dv=D_$v; E=${!dv}
  ( sleep 30 ) | "$PEER" $v $E 1 robot-e 200 > /dev/null & pids+=($!)
  for t in descriptors merge_result submap_reply status; do
    timeout 25 "$FRAME" echo $t --backend $v --domain $E --count 2 --timeout 20 > "$dir/echo.jsonl" 2> "$dir/err" ||
      fail "$v echo $t: exit $? $(cat "$dir/err")"
    [ "$(wc -l < "$dir/echo.jsonl")" -eq 2 ] || fail "$v echo $t: not 2 lines"
    python3 - "$dir/echo.jsonl" "$t" <<'PY' || fail "$v echo $t: $(head -1 "$dir/echo.jsonl")"
import json, sys
for line in open(sys.argv[1]):
    j = json.loads(line)
    assert j["topic"] == "frame/" + sys.argv[2] and j["from"] and j["valid"] is True, j
    t = sys.argv[2]
    if t == "descriptors":
        assert j["robot"] == "robot-e" and j["keyframes"] == 10 and len(j["ids"]) == 10, j
        # q packed, w not broadcast (it goes with a sphere): at most 160 B a keyframe (issue 12)
        assert j["q_codes"] == 64 and 10 * 100 < j["bytes"] <= 10 * 160, j
        assert "q" not in j and "w" not in j and "w_floats" not in j
    if t == "merge_result":
        T = j["T_own_peer"]
        assert len(T) == 4 and all(len(r) == 4 for r in T) and T[3] == [0, 0, 0, 1] and abs(T[0][3] - 12) < 1e-9, T
    if t == "submap_reply":
        assert j["points"] == 300 and j["crc_ok"] is True and len(j["crc32"]) == 8, j
    if t == "status":
        assert j["robot"] == "robot-e" and j["version"] == "0.1.0", j
PY
  done
  "$FRAME" results --backend $v --domain $E --wait 2 --json > "$dir/results.json" || fail "$v results --json"
  python3 -c "import json,sys; r=json.load(open(sys.argv[1])); T=r[0]['T_own_peer']; assert len(T)==4 and T[3]==[0,0,0,1]" \
    "$dir/results.json" || fail "$v results --json: T_own_peer is not 4x4: $(cat "$dir/results.json")"
  kill "${pids[-1]}" 2>/dev/null; wait "${pids[-1]}" 2>/dev/null
done
timeout 10 "$FRAME" echo status --domain $D --count 1 --timeout 2 > /dev/null 2>&1; rc=$?
[ $rc -eq 1 ] || fail "echo with nobody there: exit $rc, not 1 (--timeout before --count)"
echo "ok: echo on both vendors, results --json 4x4"

# --- export: unknown robot at once, partial exports ---------------------------------------
"$FRAME" simulate --out "$dir/sim" --robots 1 --keyframes 20 --seed 3 --quiet || fail "simulate"
printf 'robot_id: robot1\nnetwork: {domain_id: %d, interfaces: [lo]}\ninput: {source: replay, sequence: %s, rate_hz: 50}\n' \
  "$D" "$dir/sim/robot1" > "$dir/robot1.yaml"
"$FRAMED" --config "$dir/robot1.yaml" > "$dir/framed.log" 2>&1 & pids+=($!)
( sleep 60 ) | "$PEER" fastdds $D 1 robot-silent 500 > /dev/null & pids+=($!)
sleep 4
start=$(date +%s)
"$FRAME" export "$dir/x.pcd" --domain $D --wait 2 --frame robot9 > /dev/null 2> "$dir/err"; rc=$?
[ $rc -eq 2 ] || fail "export --frame robot9 exits $rc, not 2"
grep -q "robot9: no such robot heard" "$dir/err" || fail "export --frame robot9: $(cat "$dir/err")"
[ $(( $(date +%s) - start )) -le 6 ] || fail "export --frame robot9 took more than 6 s (fetched maps?)"
[ -e "$dir/x.pcd" ] && fail "export --frame robot9 wrote a file"
"$FRAME" export "$dir/m.pcd" --domain $D --wait 2 --timeout 0.3 --frame robot1 --json > "$dir/export.json" 2> "$dir/err"; rc=$?
[ $rc -ne 0 ] || fail "a partial export (robot-silent answers no sphere) exits 0"
grep -q "partial export: 1 of 3 robots" "$dir/err" || fail "partial export: no warning: $(cat "$dir/err")"
python3 - "$dir/export.json" <<'PY' || fail "export --json: $(cat "$dir/export.json")"
import json, sys
j = json.load(open(sys.argv[1]))
assert j["output"].endswith("m.pcd") and j["reference"] == "robot1" and j["partial"] is True and j["points"] > 0, j
st = {r["robot"]: r for r in j["robots"]}
assert st["robot1"]["state"] == "reference" and st["robot1"]["points"] > 0 and len(st["robot1"]["T_ref_robot"]) == 4, st
assert st["robot-silent"]["state"] == "no_map" and st["robot-silent"]["T_ref_robot"] is None, st
assert st["peer-x"]["state"] == "not_heard", st  # named by robot-silent's result only
PY
"$FRAME" export "$dir/m2.pcd" --domain $D --wait 2 --timeout 0.3 --frame robot1 --allow-partial > /dev/null 2> "$dir/err" ||
  fail "--allow-partial: exit $?"
[ -s "$dir/m2.pcd" ] || fail "--allow-partial wrote no map"
echo "ok: export --frame robot9 at once, partial export warned (exit $rc), --allow-partial 0, --json"
echo "ok"
