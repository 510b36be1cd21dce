#!/usr/bin/env bash
# FRAME fault suite (issue #9 part 8): framed daemons in network namespaces this script
# creates, joined by one veth pair, under faults:
#   loss    20 % and 50 % UDP loss (nftables, each datagram crossing the veth dropped with
#           that probability; 0 % as the reference), a Fast DDS pair, a Cyclone pair and a
#           mixed pair: both robots must merge with each other;
#   kill    the responder killed with SIGKILL while the requester fetches its spheres,
#           restarted on the same state directory (Fast DDS pair, Cyclone pair, Cyclone
#           requester with a Fast DDS responder): both must merge after the restart;
#   six     six daemons, 4 Fast DDS + 2 Cyclone, three in each namespace: every pair
#           merged or composed.
# A pair counts when its T12 is within 0.10 m / 0.5 deg of the simulation's ground truth.
# One report line a case: `tried N survived N lost N` plus the figures; exit 0 when every
# case survived, 1 when one was lost, 77 (ctest SKIP_RETURN_CODE) when the machine does
# not allow network namespaces (the reason is printed).
#
#   tests/fault/fault_suite.sh BUILD_DIR [REPORT_FILE]
#   FAULT_CASES="loss kill six"  (default: all)   FAULT_TRIES=1  (runs a case)
#   FAULT_LOSS="0 20 50"  (loss percentages of the loss case)   FAULT_BUDGET_S=150 (a case)
#   FAULT_DEADLINE_S=1500 (the whole run)
#
# THE NETWORK RULE: the daemons run only inside the two namespaces made here; their only
# interfaces are lo and one end of the veth pair, whose other end is in the other
# namespace (nothing is attached to the host's namespace). An nftables output rule in each
# namespace drops every packet to an address other than 127.0.0.0/8 and the two veth
# addresses (multicast discovery included: discovery goes through unicast `peers`), and
# every IPv6 packet that does not leave through lo. Both namespaces are deleted on every
# exit path (trap).
set -uo pipefail

BUILD=$(cd "${1:?usage: fault_suite.sh BUILD_DIR [REPORT_FILE]}" && pwd)
REPORT=${2:-}
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
CASES=${FAULT_CASES:-loss kill six}
TRIES=${FAULT_TRIES:-1}
LOSSES=${FAULT_LOSS:-0 20 50}
BUDGET_S=${FAULT_BUDGET_S:-150}   # a case's merges must all hold within this (s)
# The whole run ends by itself before ctest's TIMEOUT (1800 s) could kill it without its
# trap: a case that would start later is reported lost, a case's budget is cut to fit.
DEADLINE_S=${FAULT_DEADLINE_S:-1500}
FRAME="$BUILD/daemon/frame"
FRAMED="$BUILD/daemon/framed"

skip() { echo "fault_suite: SKIPPED: $*" >&2; exit 77; }
die() { echo "fault_suite: ERROR: $*" >&2; exit 1; }

# ---- can this machine do it? ------------------------------------------------------------
[ -x "$FRAMED" ] && [ -x "$FRAME" ] || die "framed/frame not built in $BUILD"
[ "$(id -u)" -eq 0 ] || skip "needs root to create network namespaces (running as uid $(id -u))"
command -v ip >/dev/null || skip "iproute2 ('ip') is not installed"
command -v nft >/dev/null || skip "nftables ('nft') is not installed"
command -v python3 >/dev/null || skip "python3 is not installed"

# Names and addresses from the pid: two runs never share a namespace, a subnet or a DDS
# domain (Fast DDS shared memory is per host, and namespaces with the same addresses
# would look like one host to it).
TAG="f$$"
NS_A="frame-fault-$$-a"
NS_B="frame-fault-$$-b"
IF_A="${TAG}a"   # interface names: at most 15 characters
IF_B="${TAG}b"
NET="10.201.$(( $$ % 250 ))"
ADDR_A="$NET.1"
ADDR_B="$NET.2"
DOMAIN=$(( 100 + $$ % 120 ))
WORK=$(mktemp -d "${TMPDIR:-/tmp}/frame_fault_$$.XXXXXX")
KEYFRAMES=60
RATE_HZ=20
MIN_KEYFRAMES=20

pids=()
created=()
cleanup() {
  local p ns
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  for ns in "${created[@]}"; do ip netns del "$ns" 2>/dev/null; done
  if [ "${keep_work:-0}" = 1 ]; then echo "fault_suite: logs kept in $WORK" >&2; else rm -rf "$WORK"; fi
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# ---- the two namespaces -----------------------------------------------------------------
# Namespaces of an earlier run that was killed before its trap ran (its pid is gone).
for old in $(ip netns list 2>/dev/null | sed -n 's/^\(frame-fault-[0-9]*-[ab]\).*/\1/p'); do
  old_pid=${old#frame-fault-}; old_pid=${old_pid%-*}
  kill -0 "$old_pid" 2>/dev/null || { ip netns del "$old" && echo "fault_suite: removed stale namespace $old"; }
done
err=$(ip netns add "$NS_A" 2>&1) || skip "'ip netns add' failed: $err"
created+=("$NS_A")
ip netns add "$NS_B" || die "ip netns add $NS_B"
created+=("$NS_B")
# Both ends are created directly inside the namespaces: never an interface in the host's.
ip link add "$IF_A" netns "$NS_A" type veth peer name "$IF_B" netns "$NS_B" || die "veth pair"
for side in A B; do
  ns_var=NS_$side; if_var=IF_$side; addr_var=ADDR_$side
  ns=${!ns_var}; ifn=${!if_var}; addr=${!addr_var}
  ip -n "$ns" link set lo up || die "lo up in $ns"
  ip -n "$ns" addr add "$addr/24" dev "$ifn" || die "address on $ifn"
  ip -n "$ns" link set "$ifn" up || die "$ifn up"
  ip netns exec "$ns" nft -f - <<EOF || die "nftables in $ns"
table inet frame_fault {
  chain guard {
    type filter hook output priority 0; policy accept;
    oifname "lo" accept
    ip daddr { 127.0.0.0/8, $ADDR_A, $ADDR_B } accept
    counter drop comment "elsewhere"
  }
  chain loss {
    type filter hook input priority 0; policy accept;
  }
}
EOF
done

# Loss on input from the veth, in both namespaces: each UDP datagram that crosses it (after
# reassembly: a fragmented datagram is lost whole, as one lost fragment would lose it) is
# counted, then dropped with probability pct %.
set_loss() {
  local pct=$1 side ns ifn match
  [[ "$pct" =~ ^[0-9]+$ ]] && [ "$pct" -le 100 ] || die "loss '$pct' is not a percentage 0..100"
  # numgen random mod 100 gives 0..99; 100 % is every datagram.
  match=(numgen random mod 100 '<' "$pct")
  [ "$pct" -eq 100 ] && match=()
  for side in A B; do
    ns_var=NS_$side; if_var=IF_$side; ns=${!ns_var}; ifn=${!if_var}
    ip netns exec "$ns" nft flush chain inet frame_fault loss || die "nft flush in $ns"
    ip netns exec "$ns" nft add rule inet frame_fault loss iifname "$ifn" meta l4proto udp counter \
      comment '"seen"' || die "nft counter rule in $ns"
    if [ "$pct" -gt 0 ]; then
      ip netns exec "$ns" nft add rule inet frame_fault loss iifname "$ifn" meta l4proto udp \
        "${match[@]}" counter drop comment '"lost"' || die "nft loss rule in $ns"
    fi
  done
}
# "SEEN LOST": the packets counted so far by the loss chain's rules, over both namespaces,
# each namespace's two counters read in one listing (counters restart with set_loss).
loss_counts() {
  local seen=0 lost=0 side listing
  for side in A B; do
    ns_var=NS_$side
    listing=$(ip netns exec "${!ns_var}" nft list chain inet frame_fault loss 2>/dev/null)
    seen=$(( seen + $(echo "$listing" | grep 'comment "seen"' | sed -n 's/.*counter packets \([0-9]*\).*/\1/p' | awk '{s+=$1} END {print s+0}') ))
    lost=$(( lost + $(echo "$listing" | grep 'comment "lost"' | sed -n 's/.*counter packets \([0-9]*\).*/\1/p' | awk '{s+=$1} END {print s+0}') ))
  done
  echo "$seen $lost"
}
# Packets the guards dropped (any destination but loopback and the veth addresses).
guard_drops() {
  local total=0 side n
  for side in A B; do
    ns_var=NS_$side
    n=$(ip netns exec "${!ns_var}" nft list chain inet frame_fault guard 2>/dev/null |
        sed -n 's/.*counter packets \([0-9]*\).*/\1/p' | awk '{s+=$1} END {print s+0}')
    total=$(( total + n ))
  done
  echo "$total"
}

# ---- simulated robots -------------------------------------------------------------------
"$FRAME" simulate --out "$WORK/sim" --robots 6 --keyframes "$KEYFRAMES" --seed 13 --overlap 0.4 \
  --sensors vlp16 --quiet >/dev/null || die "frame simulate failed"
GT="$WORK/sim/ground_truth.yaml"

# start_daemon CASE ROBOT BACKEND SIDE -> sets $started_pid
start_daemon() {
  local case=$1 robot=$2 backend=$3 side=$4 ns_var=NS_$4 if_var=IF_$4
  local dir="$WORK/$case"
  mkdir -p "$dir"
  cat > "$dir/$robot.yaml" <<EOF
robot_id: $robot
state_dir: $dir/state_$robot
log_level: info
network: {backend: $backend, domain_id: $DOMAIN, interfaces: [${!if_var}], peers: ["$ADDR_A", "$ADDR_B"]}
input: {source: replay, sequence: $WORK/sim/$robot, rate_hz: $RATE_HZ}
daemon: {status_period_s: 0.5, batch_period_s: 0.5, min_keyframes: $MIN_KEYFRAMES, remerge_growth: 0.5, peer_timeout_s: 10, submap_timeout_s: 3}
EOF
  ip netns exec "${!ns_var}" "$FRAMED" --config "$dir/$robot.yaml" >> "$dir/$robot.log" 2>&1 &
  started_pid=$!
  pids+=("$started_pid")
}

# Every pid given still runs (none aborted or exited by itself).
all_alive() { local p; for p in "$@"; do kill -0 "$p" 2>/dev/null || return 1; done; }
# SIGTERM, wait, and forget the pids (a reaped pid may be reused: never signal it again).
stop_daemons() {
  local p q keep=()
  for p in "$@"; do kill -TERM "$p" 2>/dev/null; done
  for p in "$@"; do wait "$p" 2>/dev/null; done
  forget "$@"
}
forget() {
  local p q keep=() gone
  for q in "${pids[@]}"; do
    gone=0
    for p in "$@"; do [ "$p" = "$q" ] && gone=1; done
    [ "$gone" = 1 ] || keep+=("$q")
  done
  pids=("${keep[@]}")
}

# The budget of the next case (s): BUDGET_S, less when the deadline is near; 0 = no time.
case_budget() {
  local left=$(( DEADLINE_S - SECONDS - 30 ))
  [ "$left" -lt 10 ] && { echo 0; return; }
  [ "$left" -lt "$BUDGET_S" ] && { echo "$left"; return; }
  echo "$BUDGET_S"
}

report_lines=()
lost_total=0
# report NAME TRIED SURVIVED FIGURES: TRIES - TRIED tries did not run (the deadline): a
# failure of the suite as much as a lost one.
report() {
  local line not_run=$(( TRIES - $2 ))
  line=$(printf '%-28s tried %d survived %d lost %d  %s' "$1" "$2" "$3" $(( $2 - $3 )) "$4")
  [ "$not_run" -gt 0 ] && line+=" (not run: $not_run)"
  echo "REPORT $line"
  report_lines+=("$line")
  lost_total=$(( lost_total + TRIES - $3 ))
}

# ---- cases ------------------------------------------------------------------------------
# loss PCT BACKEND_A BACKEND_B: robot1 in A, robot2 in B.
case_loss() {
  local tried=0
  local pct=$1 backend_a=$2 backend_b=$3 try survived=0 figures="" out p1 p2 rc
  local name=$backend_a; [ "$backend_b" = "$backend_a" ] || name="$backend_a+$backend_b"
  for (( try = 1; try <= TRIES; try++ )); do
    local case="loss${pct}_${name}_$try" budget
    budget=$(case_budget)
    [ "$budget" -gt 0 ] || { figures+="the suite's deadline (${DEADLINE_S}s) was reached "; continue; }
    tried=$(( tried + 1 ))
    set_loss "$pct"
    start_daemon "$case" robot1 "$backend_a" A; p1=$started_pid
    start_daemon "$case" robot2 "$backend_b" B; p2=$started_pid
    out=$(python3 "$HERE/merges.py" "$GT" "$budget" "$WORK/$case/state_robot1:robot1" "$WORK/$case/state_robot2:robot2")
    rc=$?
    all_alive "$p1" "$p2" || { rc=1; out="$out"$'\n'"a daemon ended by itself"; }
    local seen drop
    read -r seen drop < <(loss_counts)
    stop_daemons "$p1" "$p2"
    echo "$out" | sed "s/^/  [$case] /"
    local secs
    secs=$(echo "$out" | sed -n 's/^ELAPSED //p')
    local measured="n/a"
    [ "$seen" -gt 0 ] && measured=$(awk -v d="$drop" -v r="$seen" 'BEGIN {printf "%.1f", 100 * d / r}')
    local took="merge ${secs}s"
    [ "$rc" -eq 0 ] || took="no merge within ${budget}s"
    figures+="$took (dropped ${drop} of ${seen} datagrams: ${measured} %) "
    [ "$rc" -eq 0 ] && survived=$(( survived + 1 ))
  done
  set_loss 0
  report "loss ${pct}% ${name}" "$tried" "$survived" "$figures"
}

# kill BACKEND_A BACKEND_B: robot3 (requester) in A, robot4 (responder) in B; robot4 is
# killed with SIGKILL while robot3 fetches its spheres, and restarted after 1 s.
# Mid-transfer by construction, not by timing: robot4 is frozen (SIGSTOP) the moment robot3
# logs its merge as queued, so nothing more of robot4's leaves; robot3 gets FREEZE_S to
# finish with what it already holds. No robot4 result by then means robot3 was waiting for
# robot4's spheres, and the frozen robot4 is killed. A result means every sphere had crossed
# before the freeze: that attempt is no kill mid-transfer, so it is redone on fresh state
# (at most KILL_ATTEMPTS), and counted lost only when no attempt lands mid-transfer.
KILL_ATTEMPTS=${FAULT_KILL_ATTEMPTS:-4}
FREEZE_S=1
# robot3 holds a result for robot4 (merged or composed): "yes" or "no".
has_result() {
  python3 - "$1" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1])).get("results", [])
except (OSError, ValueError):
    r = []
print("yes" if any(x.get("peer_id") == "robot4" and x.get("status") in ("merged", "composed") for x in r) else "no")
PY
}
case_kill() {
  local tried=0
  local backend_a=$1 backend_b=$2 try survived=0 figures="" p3 p4 t0 out rc mid attempt
  local name=$backend_a; [ "$backend_b" = "$backend_a" ] || name="$backend_a+$backend_b"
  for (( try = 1; try <= TRIES; try++ )); do
    local case dir budget
    budget=$(case_budget)
    [ "$budget" -gt 0 ] || { figures+="the suite's deadline (${DEADLINE_S}s) was reached "; continue; }
    tried=$(( tried + 1 ))
    mid=no
    for (( attempt = 1; attempt <= KILL_ATTEMPTS; attempt++ )); do
      case="kill_${name}_${try}_$attempt"; dir="$WORK/$case"
      start_daemon "$case" robot3 "$backend_a" A; p3=$started_pid
      start_daemon "$case" robot4 "$backend_b" B; p4=$started_pid
      # "merge with robot4 queued": robot3 is about to request robot4's spheres.
      t0=$SECONDS
      until grep -q "merge with robot4 queued" "$dir/robot3.log" 2>/dev/null || (( SECONDS - t0 > 60 )); do
        sleep 0.01
      done
      if ! grep -q "merge with robot4 queued" "$dir/robot3.log" 2>/dev/null; then
        echo "  [$case] robot3 queued no merge with robot4 within 60 s"
        stop_daemons "$p3" "$p4"; mid=never; break
      fi
      kill -STOP "$p4"
      sleep "$FREEZE_S"
      [ "$(has_result "$dir/state_robot3/results.json")" = no ] && mid=yes
      kill -KILL "$p4"; wait "$p4" 2>/dev/null; forget "$p4"
      [ "$mid" = yes ] && break
      echo "  [$case] robot3 had every sphere before robot4 froze: not a mid-transfer kill, attempt redone"
      stop_daemons "$p3"
    done
    case $mid in
      never) figures+="no merge queued before the kill "; continue ;;
      no) figures+="no mid-transfer kill in $KILL_ATTEMPTS attempts "
          echo "  [$case] no attempt landed mid-transfer: counted lost"; continue ;;
    esac
    sleep 1
    start_daemon "$case" robot4 "$backend_b" B; p4=$started_pid
    out=$(python3 "$HERE/merges.py" "$GT" "$budget" "$dir/state_robot3:robot3" "$dir/state_robot4:robot4")
    rc=$?
    all_alive "$p3" "$p4" || { rc=1; out="$out"$'\n'"a daemon ended by itself"; }
    stop_daemons "$p3" "$p4"
    echo "$out" | sed "s/^/  [$case] /"
    if [ "$rc" -eq 0 ]; then
      figures+="killed mid-transfer (attempt $attempt), both merged $(echo "$out" | sed -n 's/^ELAPSED //p')s after the restart "
    else
      figures+="killed mid-transfer (attempt $attempt), no merge within ${budget}s of the restart "
    fi
    [ "$rc" -eq 0 ] && survived=$(( survived + 1 ))
  done
  report "kill -9 ${name}" "$tried" "$survived" "$figures"
}

# six: 4 Fast DDS + 2 Cyclone, robots 1-3 in A, 4-6 in B.
case_six() {
  local tried=0
  local try survived=0 figures="" ps=() args=() i out rc
  local vendors=(fastdds cyclonedds fastdds fastdds cyclonedds fastdds)
  for (( try = 1; try <= TRIES; try++ )); do
    local case="six_$try" budget
    budget=$(case_budget)
    [ "$budget" -gt 0 ] || { figures+="the suite's deadline (${DEADLINE_S}s) was reached "; continue; }
    tried=$(( tried + 1 ))
    ps=(); args=()
    for i in 1 2 3 4 5 6; do
      local side=A; [ "$i" -gt 3 ] && side=B
      start_daemon "$case" "robot$i" "${vendors[$((i - 1))]}" "$side"; ps+=("$started_pid")
      args+=("$WORK/$case/state_robot$i:robot$i")
    done
    out=$(python3 "$HERE/merges.py" "$GT" "$budget" "${args[@]}")
    rc=$?
    all_alive "${ps[@]}" || { rc=1; out="$out"$'\n'"a daemon ended by itself"; }
    stop_daemons "${ps[@]}"
    echo "$out" | sed "s/^/  [$case] /"
    if [ "$rc" -eq 0 ]; then
      figures+="30 directed results in $(echo "$out" | sed -n 's/^ELAPSED //p')s "
    else
      figures+="$(echo "$out" | grep -c ': none\|(OFF)') of 30 directed results missing or off after ${budget}s "
    fi
    [ "$rc" -eq 0 ] && survived=$(( survived + 1 ))
  done
  report "six daemons 4 fastdds+2 cyclone" "$tried" "$survived" "$figures"
}

echo "fault_suite: namespaces $NS_A ($IF_A $ADDR_A) and $NS_B ($IF_B $ADDR_B), DDS domain $DOMAIN, work $WORK"
for c in $CASES; do
  case $c in
    loss)
      for pair in "fastdds fastdds" "cyclonedds cyclonedds" "fastdds cyclonedds"; do
        for pct in $LOSSES; do case_loss "$pct" $pair; done
      done ;;
    kill) for pair in "fastdds fastdds" "cyclonedds cyclonedds" "cyclonedds fastdds"; do case_kill $pair; done ;;
    six) case_six ;;
    *) die "unknown case '$c' (loss kill six)" ;;
  esac
done

echo "fault_suite: packets the guard kept from any other destination: $(guard_drops)"
echo "== fault suite report =="
printf '%s\n' "${report_lines[@]}"
if [ -n "$REPORT" ]; then printf '%s\n' "${report_lines[@]}" > "$REPORT"; fi
if [ "$lost_total" -gt 0 ]; then keep_work=1; exit 1; fi
exit 0
