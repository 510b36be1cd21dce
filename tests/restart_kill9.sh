#!/usr/bin/env bash
# Restart without loss, with kill -9: two real framed processes on loopback DDS replay two
# simulated robots with a state_dir each. One of them, picked at random, is killed with
# SIGKILL at a random point of one of three phases (ingest: its replay is running; merge:
# a merge was just queued; persist: a state file is being written, caught by polling for
# the temporary file), TRIES times in all, and restarted. After every kill and restart:
#   - results.json is valid JSON and keyframes.bin has a sound header and CRCs (no
#     half-written file), no .corrupt- file ever appears;
#   - the restart removed the temporary files the killed process left;
#   - the keyframes the restarted daemon restored >= the keyframes in keyframes.bin at the
#     kill (nothing persisted is lost);
# and once the replays ended and the merges settled, both robots hold the same results as a
# run without kills: the same peers merged, transforms within 1 cm / 0.05 deg.
#
#   restart_kill9.sh FRAME FRAMED [BACKEND]     (BACKEND: cyclonedds (default) or fastdds)
# Environment: SEED (default 9), TRIES (default 20), KEEP=1 keeps the work directory.
# Every DDS participant is bound to loopback (interfaces: [lo]).
set -euo pipefail
FRAME=$1
FRAMED=$2
BACKEND=${3:-cyclonedds}
SEED=${SEED:-9}
TRIES=${TRIES:-20}
KEYFRAMES=40
RATE=5
ROBOTS=(robot1 robot2)
RANDOM=$SEED

dir=$(mktemp -d)
declare -A PID=() START=()
cleanup() {
  for r in "${!PID[@]}"; do kill -9 "${PID[$r]}" 2>/dev/null || true; done
  for r in "${!PID[@]}"; do wait "${PID[$r]}" 2>/dev/null || true; done
  if [ "${KEEP:-0}" = 1 ]; then echo "kept $dir"; else rm -rf "$dir"; fi
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
say() { echo "== $*"; }
t_begin=$(date +%s)

# The state files, checked the way the daemon reads them (header layout: state_store.hpp).
cat > "$dir/check_state.py" <<'PY'
import json, os, struct, sys, zlib
d = sys.argv[1]
kf = 0
p = os.path.join(d, "results.json")
if os.path.exists(p):
    j = json.load(open(p))                     # raises on a half-written file
    assert isinstance(j.get("results"), list), "results.json without results"
p = os.path.join(d, "keyframes.bin")
if os.path.exists(p):
    b = open(p, "rb").read()
    assert b[:8] == b"FRAMEKF\0", "bad magic"
    o = 8
    (version,) = struct.unpack_from("<I", b, o); o += 4
    assert version == 1, version
    for _ in range(2):
        (n,) = struct.unpack_from("<H", b, o); o += 2 + n
    q, w, voxel, nkf, npts = struct.unpack_from("<IIdQQ", b, o); o += 4 + 4 + 8 + 8 + 8
    o += 1 + 4 + 8 + 8 + 8 + 1
    payload, pcrc = struct.unpack_from("<QI", b, o); o += 12
    (hcrc,) = struct.unpack_from("<I", b, o)
    assert zlib.crc32(b[:o]) == hcrc, "header crc"
    assert len(b) - o - 4 == payload, "payload size"
    assert zlib.crc32(b[o + 4:]) == pcrc, "payload crc"
    assert payload == nkf * (4 + 96 + 4 * (q + w)) + npts * 12, "counts"
    kf = nkf
print(kf)
PY

# Results of a finished run against the run without kills. The same keyframe pair must give
# the same transform (1 cm / 0.05 deg). A kill can cut a merge's sphere requests short so that
# another candidate pair wins with a better score, and a result is replaced only by a better
# one: then both must agree within the sum of the two fits' accuracy (2 cm / 0.1 deg) and
# each be as close to the simulator's ground truth.
cat > "$dir/compare.py" <<'PY'
import json, math, re, sys
def load(d, r):
    j = json.load(open(f"{d}/{r}/results.json"))
    return {x["peer_id"]: x for x in j["results"]}, j["keyframes"]
def mat(p): return [list(row) for row in p]  # 4x4 row-major (daemon/transform_json.hpp)
def mul(A, B): return [[sum(A[i][k] * B[k][j] for k in range(4)) for j in range(4)] for i in range(4)]
def inv(T):
    R = [[T[j][i] for j in range(3)] for i in range(3)]
    t = [-sum(R[i][k] * T[k][3] for k in range(3)) for i in range(3)]
    return [R[0] + [t[0]], R[1] + [t[1]], R[2] + [t[2]], [0, 0, 0, 1]]
def diff(A, B):
    E = mul(inv(A), B)
    c = max(-1.0, min(1.0, (E[0][0] + E[1][1] + E[2][2] - 1) / 2))
    return 100 * math.sqrt(sum(E[i][3] ** 2 for i in range(3))), math.degrees(math.acos(c))
def ground_truth(path):
    W, robot, rows = {}, None, []
    for line in open(path):
        m = re.match(r"^  (\w+):\s*$", line)
        if m: robot = m.group(1)
        m = re.match(r"^\s+- \[(.*)\]\s*$", line)
        if m and robot:
            rows.append([float(v) for v in m.group(1).split(",")])
            if len(rows) == 4: W[robot], rows = rows, []
    return W
base, kill, n, gt = sys.argv[1], sys.argv[2], int(sys.argv[3]), ground_truth(sys.argv[4])
ok = True
for r in sys.argv[5:]:
    a, ka = load(base, r)
    b, kb = load(kill, r)
    ma = sorted(p for p, x in a.items() if x["status"] == "merged")
    mb = sorted(p for p, x in b.items() if x["status"] == "merged")
    print(f"{r}: keyframes {ka} / {kb}; merged with {ma} / {mb} (without / with kills)")
    if not ma: print(f"  {r}: the run without kills merged nothing: the comparison would prove nothing"); ok = False
    if ma != mb or kb != n or ka != n: ok = False
    for p in set(ma) & set(mb):
        A, B = mat(a[p]["T_own_peer"]), mat(b[p]["T_own_peer"])
        G = mul(inv(gt[r]), gt[p])
        dt, dr = diff(A, B)
        ga, gb = diff(G, A), diff(G, B)
        pa, pb = (a[p]["own_keyframe"], a[p]["peer_keyframe"]), (b[p]["own_keyframe"], b[p]["peer_keyframe"])
        same = pa == pb
        lim_t, lim_r = (1.0, 0.05) if same else (2.0, 0.1)
        print(f"  {r} <- {p}: keyframes {pa} / {pb}: |dt| {dt:.2f} cm, rotation {dr:.4f} deg "
              f"(limit {lim_t} cm / {lim_r} deg); to ground truth {ga[0]:.2f} / {gb[0]:.2f} cm, "
              f"{ga[1]:.4f} / {gb[1]:.4f} deg")
        if dt > lim_t or dr > lim_r: ok = False
        if not same and (gb[0] > 2.0 or gb[1] > 0.1): ok = False
sys.exit(0 if ok else 1)
PY

"$FRAME" simulate --robots 2 --sensors vlp16,os1-64 --keyframes $KEYFRAMES --overlap 0.5 --seed 21 --quiet \
  --out "$dir/sim" >/dev/null

write_config() {  # run robot domain rate_hz
  mkdir -p "$dir/$1/state/$2" "$dir/$1/logs"
  # min_keyframes = the whole sequence: merges run on the full maps, so a run with kills
  # can be compared with one without.
  cat > "$dir/$1/$2.yaml" <<EOF
robot_id: $2
state_dir: $dir/$1/state/$2
network: {backend: $BACKEND, domain_id: $3, interfaces: [lo]}
input: {source: replay, sequence: $dir/sim/$2, rate_hz: $4}
daemon: {min_keyframes: $KEYFRAMES, status_period_s: 0.5, peer_timeout_s: 4, submap_timeout_s: 1, submap_retries: 1}
EOF
}
declare -A NSTART=()
start() {  # run robot
  local n=$(( ${NSTART[$1/$2]:-0} + 1 ))
  NSTART[$1/$2]=$n
  LOG[$2]="$dir/$1/logs/$2.$n.log"
  "$FRAMED" --config "$dir/$1/$2.yaml" > "${LOG[$2]}" 2>&1 &
  PID[$2]=$!
}
declare -A LOG=()

# Settled: every replay finished, a merged result for the peer and all its descriptors, no
# merge queued without its result, and so for 3 s in a row.
settled_once() {  # run
  local r peer
  for r in "${ROBOTS[@]}"; do
    peer=$([ "$r" = robot1 ] && echo robot2 || echo robot1)
    kill -0 "${PID[$r]}" 2>/dev/null || fail "$r exited (see ${LOG[$r]}): $(tail -3 "${LOG[$r]}")"
    grep -q "replay finished" "${LOG[$r]}" || return 1
    # A merged result for the peer, and the peer's whole descriptor set held (a restarted
    # robot's descriptors must reach the peer after its restart was noticed there).
    python3 - "$dir/$1/state/$r/results.json" "$peer" "$KEYFRAMES" 2>/dev/null <<'PY' || return 1
import json, sys
j = json.load(open(sys.argv[1]))
peer, n = sys.argv[2], int(sys.argv[3])
merged = any(x["peer_id"] == peer and x["status"] == "merged" for x in j["results"])
held = any(p["robot"] == peer and p["state"] == "active" and p["keyframes"] == n for p in j["peers"])
sys.exit(0 if merged and held else 1)
PY
    [ "$(grep -c "merge with .* queued" "${LOG[$r]}")" = "$(grep -c "T12 \|no overlap with\|merge with .* failed" "${LOG[$r]}")" ] || return 1
  done
}
wait_settled() {  # run timeout_s
  local stable=0 t0=$(date +%s)
  while [ $stable -lt 3 ]; do
    if settled_once "$1"; then stable=$((stable + 1)); else stable=0; fi
    [ $(( $(date +%s) - t0 )) -lt "$2" ] || fail "run $1 did not settle within $2 s (logs: $dir/$1/logs)"
    sleep 1
  done
}
stop_all() {
  for r in "${ROBOTS[@]}"; do kill -TERM "${PID[$r]}"; done
  for r in "${ROBOTS[@]}"; do wait "${PID[$r]}" || fail "$r exited $? on SIGTERM"; unset "PID[$r]"; done
}

D1=$((150 + RANDOM % 40)); D2=$((190 + RANDOM % 40))
say "run without kills ($BACKEND, domain $D1)"
# The run without kills replays fast: with min_keyframes the whole sequence, its results
# do not depend on the rate.
for r in "${ROBOTS[@]}"; do write_config base "$r" "$D1" 20; start base "$r"; done
wait_settled base 90
stop_all
say "baseline settled after $(( $(date +%s) - t_begin )) s"

say "run with $TRIES kill -9 ($BACKEND, domain $D2, seed $SEED)"
for r in "${ROBOTS[@]}"; do write_config kill "$r" "$D2" $RATE; start kill "$r"; done
phases=(ingest merge merge persist)
declare -A HIT=()
for ((i = 1; i <= TRIES; i++)); do
  victim=${ROBOTS[$((RANDOM % 2))]}
  other=$([ "$victim" = robot1 ] && echo robot2 || echo robot1)
  # The first third of the tries, while a replay runs (no merge yet: min_keyframes is the
  # whole sequence): ingest and persist (snapshots are written then) alternate; afterwards
  # merge, merge, persist.
  if [ $((3 * i)) -le "$TRIES" ] && { ! grep -q "replay finished" "${LOG[$victim]}" || ! grep -q "replay finished" "${LOG[$other]}"; }; then
    if [ $((i % 2)) = 1 ]; then
      phase=ingest
      grep -q "replay finished" "${LOG[$victim]}" && victim=$other
    else
      phase=persist
    fi
  else
    phase=${phases[$(( 1 + i % 3 ))]}
  fi
  state="$dir/kill/state/$victim"
  pid=${PID[$victim]}
  hit=$phase
  case $phase in
    ingest)
      sleep "0.$((2 + RANDOM % 8))"
      grep -q "replay finished" "${LOG[$victim]}" && hit="ingest(after its end)"
      kill -9 "$pid" ;;
    merge)
      # A merge in flight on either robot (the victim merging, or serving the spheres of the
      # other's merge); a restart queues one on the restarted robot at least.
      t0=$(date +%s)
      hit="merge(none queued)"
      while [ $(( $(date +%s) - t0 )) -lt 6 ] && [ "$hit" != merge ]; do
        for r in "$victim" "$other"; do
          q=$(grep -c "merge with .* queued" "${LOG[$r]}" || true)
          d=$(grep -c "T12 \|no overlap with\|merge with .* failed" "${LOG[$r]}" || true)
          if [ "$q" -gt "$d" ]; then hit=merge; fi
        done
        sleep 0.05
      done
      sleep "0.$((RANDOM % 5))"
      kill -9 "$pid" ;;
    persist)
      # Poll for a temporary state file and kill while it exists (a write in progress).
      hit=$(python3 - "$state" "$pid" <<'PY'
import os, signal, sys, time
d, pid = sys.argv[1], int(sys.argv[2])
end = time.time() + 5
while time.time() < end:
    try:
        names = os.listdir(d)
    except FileNotFoundError:
        names = []
    if any(".tmp." in n for n in names):
        os.kill(pid, signal.SIGKILL); print("persist(mid-write)"); sys.exit(0)
os.kill(pid, signal.SIGKILL); print("persist(no write caught)")
PY
) ;;
  esac
  wait "$pid" 2>/dev/null || true
  HIT[$hit]=$(( ${HIT[$hit]:-0} + 1 ))
  persisted=$(python3 "$dir/check_state.py" "$state") || fail "try $i: state of $victim unreadable after kill -9 ($hit)"
  left=$(ls "$state" | grep -c "\.tmp\." || true)
  restarts_seen=$(grep -c "peer $victim restarted" "${LOG[$other]}" || true)
  knew=$(grep -c "discovered peer $victim\|peer $victim restarted" "${LOG[$other]}" || true)
  start kill "$victim"
  t0=$(date +%s)
  until grep -q "state: restored" "${LOG[$victim]}"; do
    [ $(( $(date +%s) - t0 )) -lt 20 ] || fail "try $i: $victim did not restart: $(tail -3 "${LOG[$victim]}")"
    sleep 0.05
  done
  restored=$(grep -oE "restored [0-9]+ keyframes" "${LOG[$victim]}" | head -1 | awk '{print $2}')
  [ "$restored" -ge "$persisted" ] || fail "try $i: $victim restored $restored keyframes, $persisted were persisted"
  ls "$state" | grep -q "\.tmp\.$pid\$" && fail "try $i: the killed process's temporary file is still there"
  ls "$dir"/kill/state/*/ | grep -q "\.corrupt-" && fail "try $i: a state file was found corrupt: $(grep -h "moved aside" "$dir"/kill/logs/*.log)"
  # The peer must hold the restarted robot's whole descriptor set again: it resets what it
  # holds of a robot when it notices the restart, so what it holds afterwards came from the
  # restarted process (a results.json of the peer written after the reset says how many).
  back=""
  if [ "$restored" -eq $KEYFRAMES ]; then
    t0=$(date +%s%3N)
    # (A peer that never heard the killed process has nothing of it to reset.)
    until [ "$knew" = 0 ] || [ "$(grep -c "peer $victim restarted" "${LOG[$other]}" || true)" -gt "$restarts_seen" ]; do
      [ $(( $(date +%s%3N) - t0 )) -lt 20000 ] || fail "try $i: $other did not notice $victim's restart within 20 s"
      sleep 0.05
    done
    python3 - "$dir/kill/state/$other/results.json" "$victim" $KEYFRAMES "$(date +%s.%N)" <<'PY' ||
import json, os, sys, time
path, victim, n, seen = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
end = time.time() + 20
while time.time() < end:
    try:
        if os.stat(path).st_mtime > seen:
            j = json.load(open(path))
            if any(p["robot"] == victim and p["keyframes"] == n for p in j["peers"]): sys.exit(0)
    except (OSError, ValueError):
        pass
    time.sleep(0.1)
sys.exit(1)
PY
      fail "try $i: $other did not get $victim's $KEYFRAMES descriptors back within 20 s of noticing its restart"
    back=", $other holds its $KEYFRAMES descriptors again $(( $(date +%s%3N) - t0 )) ms after the restart"
  fi
  echo "try $i: kill -9 $victim ($hit): $persisted keyframes persisted, $left temporary file(s) left, restored $restored$back"
done
summary=""
for h in "${!HIT[@]}"; do summary+="$h ${HIT[$h]}, "; done
say "kills by phase: ${summary%, }"
[ "$TRIES" -lt 3 ] || [ $(( ${HIT[ingest]:-0} + ${HIT[merge]:-0} )) -gt 0 ] || fail "no kill hit ingest or a merge"
wait_settled kill 120
for r in "${ROBOTS[@]}"; do python3 "$dir/check_state.py" "$dir/kill/state/$r" >/dev/null; done
stop_all
say "compare with the run without kills"
python3 "$dir/compare.py" "$dir/base/state" "$dir/kill/state" $KEYFRAMES "$dir/sim/ground_truth.yaml" "${ROBOTS[@]}" ||
  fail "the results after kills differ from the run without kills"
ls "$dir"/kill/state/*/ | grep -q "\.tmp\.\|\.corrupt-" && fail "temporary or corrupt files left at the end"
say "passed in $(( $(date +%s) - t_begin )) s"
