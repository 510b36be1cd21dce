#!/usr/bin/env bash
# ctest systemd_sandbox: framed still works under the unit's own sandbox. The [Service]
# properties of systemd/framed@.service are applied with `systemd-run` to two built framed
# (Fast DDS and Cyclone DDS). Each must send READY=1 on its NOTIFY_SOCKET, discover the other
# (results.json) and keep running; then SIGTERM stops each with exit 0.
#
# Where: a private systemd user manager started by this test, in its own mount and network
# namespaces (only loopback: DDS cannot leave; the host's systemd, if any, is never touched).
# CI machines like this one have no systemd as PID 1 (`systemd-run` has no manager to talk
# to), and `systemd --user` refuses to start unless /run/systemd/system exists: the test
# makes that marker only inside its private mount namespace.
# NOTIFY_SOCKET is the test's own (a datagram socket it reads), with Type=exec: this user
# manager loses the notifications of sandboxed services (ProtectProc= and others), which
# says nothing about framed, so READY=1, STATUS= and STOPPING=1 are checked here directly.
# WatchdogSec= is left out with it (the manager would never hear the pings).
#
# A user manager cannot apply every property the system manager applies, and this VM refuses
# some mount namespaces: properties are added one by one while /bin/true still starts under
# all of them (same state directory, same socket); one that stops /bin/true is reported as
# not testable here. A property under which /bin/true runs and framed does not fails the
# test. The IP allow list is checked both ways: with IPAddressAllow= removed the daemons
# must not find each other (where this kernel enforces IPAddressDeny= at all).
#
# Usage: systemd_sandbox.sh UNIT_FILE FRAMED CONFIG. Exit 77 (skipped) when no user manager
# can run here (not root, no unshare, no systemd).
set -euo pipefail
unit="$1"; framed="$(realpath "$2")"; config="$(realpath "$3")"
domain=97   # any: the network namespace is this test's own
skip() { echo "SKIP: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }
[ "$(id -u)" -eq 0 ] || skip "needs root (a private user manager in new namespaces)"
for t in unshare systemd-run systemctl ip python3; do command -v $t >/dev/null || skip "$t not found"; done
[ -x /lib/systemd/systemd ] || skip "/lib/systemd/systemd not found"
[ -x "$framed" ] || fail "$framed is not built"

# Not under /tmp or /var/tmp: PrivateTmp= would hide the manager's notify socket and the
# state directories from the daemons.
tmp=$(mktemp -d /run/frame-sandbox.XXXXXX)
export XDG_RUNTIME_DIR="$tmp/xdg"
mkdir -m 700 "$XDG_RUNTIME_DIR"
# The daemons (DynamicUser=) reach their notify sockets and state directories through $tmp.
chmod 755 "$tmp"
mkdir -m 1777 "$tmp/state" "$tmp/notify"
mgr_pid=""
listeners=()
cleanup() {
  for l in "${listeners[@]}"; do kill "$l" 2>/dev/null || true; done
  if [ -n "$mgr_pid" ]; then
    # unshare ignores SIGTERM while it waits for its child: ask the manager to exit (it stops
    # its units first), then make sure.
    timeout 10 systemctl --user exit >/dev/null 2>&1 || true
    for _ in $(seq 50); do kill -0 "$mgr_pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$mgr_pid" 2>/dev/null || true
    wait "$mgr_pid" 2>/dev/null || true
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT

# ---- the private manager
cat > "$tmp/manager.sh" <<'EOS'
set -e
mount -t tmpfs tmpfs /run/systemd
mkdir -p /run/systemd/system
ip link set lo up
exec /lib/systemd/systemd --user
EOS
XDG_STATE_HOME="$tmp/state" unshare --mount --propagation private --net --fork --kill-child \
  bash "$tmp/manager.sh" > "$tmp/manager.log" 2>&1 &
mgr_pid=$!
for _ in $(seq 100); do
  [ -S "$XDG_RUNTIME_DIR/systemd/private" ] && systemctl --user is-system-running >/dev/null 2>&1 && break
  systemctl --user is-system-running 2>/dev/null | grep -qE 'running|degraded|offline' && break
  kill -0 "$mgr_pid" 2>/dev/null || { cat "$tmp/manager.log"; skip "systemd --user does not start here"; }
  sleep 0.1
done
[ -S "$XDG_RUNTIME_DIR/systemd/private" ] || skip "systemd --user did not open its socket in 10 s"

# ---- the unit's [Service] properties
# Not sandboxing (or replaced here): the command, the restart policy (a failure must show),
# the state directory (StateDirectory= below, per daemon).
not_sandbox=" ExecStart Restart RestartSec RestartPreventExitStatus StateDirectory StateDirectoryMode Type NotifyAccess WatchdogSec "
props=()
while IFS= read -r line; do
  key=${line%%=*}
  case "$not_sandbox" in *" $key "*) continue;; esac
    case " ${FRAME_SANDBOX_EXCLUDE:-} " in *" $key "*) echo "excluded by FRAME_SANDBOX_EXCLUDE: $line"; continue;; esac
  props+=("$line")
done < <(awk '/^\[/{s=$0; next} s=="[Service]" && /^[A-Za-z]+=/{print}' "$unit")
[ ${#props[@]} -ge 20 ] || fail "only ${#props[@]} properties read from $unit"

# What every run gets: the test's notify socket, a writable state directory, its own log.
harness() {  # harness NAME
  printf -- '-p\n%s\n' Type=exec "Environment=NOTIFY_SOCKET=$tmp/notify/$1.sock" \
    "ReadWritePaths=$tmp/state" "StandardOutput=append:$tmp/$1.log" "StandardError=append:$tmp/$1.log"
}
applied=(); untestable=()
n=0
for p in "${props[@]}"; do
  n=$((n + 1))
  args=()
  for q in "${applied[@]}" "$p"; do args+=(-p "$q"); done
  mapfile -t h < <(harness probe)
  if systemd-run --user --quiet --wait --collect "${h[@]}" "${args[@]}" --unit="probe-$n" /bin/true >/dev/null 2>&1; then
    applied+=("$p")
  else
    untestable+=("$p")
  fi
done
echo "applied (${#applied[@]} of ${#props[@]}): ${applied[*]}"
[ ${#untestable[@]} -eq 0 ] || echo "NOT TESTABLE HERE (/bin/true cannot start with them in this user manager): ${untestable[*]}"
[ ${#applied[@]} -ge 15 ] || skip "this user manager applies only ${#applied[@]} of the unit's properties"

# start NAME BACKEND PROPS...: framed as a transient notify unit (returns after READY=1)
start() {
  local name="$1" backend="$2"; shift 2
  local args=()
  for p in "$@"; do args+=(-p "$p"); done
  rm -f "$tmp/notify/$name.sock"; : > "$tmp/notify/$name.txt"
  python3 -c '
import os, socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(sys.argv[1]); os.chmod(sys.argv[1], 0o777)
with open(sys.argv[2], "a", buffering=1) as f:
    while True:
        f.write(s.recv(4096).decode(errors="replace").replace("\n", " ") + "\n")
' "$tmp/notify/$name.sock" "$tmp/notify/$name.txt" &
  listeners+=($!)
  for _ in $(seq 50); do [ -S "$tmp/notify/$name.sock" ] && break; sleep 0.1; done
  mapfile -t h < <(harness "$name")
  systemd-run --user --quiet --unit="framed-$name" "${h[@]}" "${args[@]}" \
    "$framed" --config "$config" --robot-id "$name" --backend "$backend" --domain "$domain" \
    --state-dir "$tmp/state/$name"
}
notified() { grep -q "$2" "$tmp/notify/$1.txt"; }  # notified NAME MESSAGE
peers_of() {  # number of peers in NAME's results.json
  python3 -c 'import json,sys; print(len(json.load(open(sys.argv[1]))["peers"]))' "$tmp/state/$1/results.json" 2>/dev/null || echo 0
}
stop_all() {
  for r in "$@"; do systemctl --user stop "framed-$r" 2>/dev/null || true; done
  for r in "$@"; do systemctl --user reset-failed "framed-$r" 2>/dev/null || true; done
}
# One Fast DDS daemon and one Cyclone DDS daemon, each must find the other:
# - not two Fast DDS: DynamicUser= gives each instance its own uid, and Fast DDS 2.9 creates
#   its shared-memory segments 0644, so two Fast DDS participants of different users on one
#   host cannot reach each other at all (seen here: each found only the Cyclone daemon). A
#   robot runs one framed; its peers are on other hosts (UDP).
# - not two Cyclone DDS: a Fast DDS framed next to two Cyclone DDS framed aborts in Debian's
#   libfastrtps 2.9 (built with assertions), with or without any sandbox, in or out of a
#   network namespace: "OutputTrafficManager.hpp:87: set_statistics_message_data: Assertion
#   `it != collection_.end()' failed" (plain framed on loopback: 12 of 16 runs; with one
#   Cyclone peer 0 of 5, with two Fast DDS and one Cyclone 0 of 3). A transport bug, not the
#   sandbox's.
robots=(sa sb)
backends=(fastdds cyclonedds)

# ---- 1. under every applicable property: started, discovers the two others, stops with 0
for i in "${!robots[@]}"; do
  start "${robots[$i]}" "${backends[$i]}" "${applied[@]}" || {
    systemctl --user status "framed-${robots[$i]}" --no-pager 2>&1 | tail -5
    tail -20 "$tmp/${robots[$i]}.log"
    fail "framed (${backends[$i]}) did not start under the unit's sandbox"
  }
done
# Discovery within 60 s of wall time (a loaded CI machine is slow); a daemon that dies on
# the way fails the test at once, with its log.
found=0
deadline=$(( $(date +%s) + 60 ))
while [ "$(date +%s)" -lt "$deadline" ]; do
  for r in "${robots[@]}"; do
    if [ "$(systemctl --user show -p ActiveState --value "framed-$r")" != active ]; then
      tail -5 "$tmp/$r.log"
      fail "framed-$r died under the sandbox ($(systemctl --user show -p ExecMainStatus --value "framed-$r"))"
    fi
  done
  found=1
  for r in "${robots[@]}"; do [ "$(peers_of "$r")" -ge $(( ${#robots[@]} - 1 )) ] || found=0; done
  [ $found = 1 ] && break
  sleep 1
done
for r in "${robots[@]}"; do
  state=$(systemctl --user show -p ActiveState --value "framed-$r")
  status=$(grep '^STATUS=' "$tmp/notify/$r.txt" | tail -1 || true)
  echo "framed-$r: $state, status '$status', $(peers_of "$r") peers"
  [ "$state" = active ] || { tail -20 "$tmp/$r.log"; fail "framed-$r is $state under the sandbox"; }
  notified "$r" '^READY=1' || fail "framed-$r sent no READY=1 under the sandbox"
done
[ $found = 1 ] || fail "under the sandbox the daemons did not discover each other in 60 s"
for r in "${robots[@]}"; do
  pid=$(systemctl --user show -p MainPID --value "framed-$r")
  systemctl --user stop "framed-$r"
  code=$(systemctl --user show -p ExecMainStatus --value "framed-$r")
  [ "$code" = 0 ] || fail "framed-$r exited $code on SIGTERM (pid $pid)"
  notified "$r" '^STOPPING=1' || fail "framed-$r sent no STOPPING=1"
done
stop_all "${robots[@]}"
echo "ok: ${#robots[@]} daemons (${backends[*]}) under the sandbox discovered each other and stopped with 0"

# ---- 2. the IP allow list is what lets them talk: without it, no discovery
no_allow=()
for p in "${applied[@]}"; do [[ "$p" == IPAddressAllow=* ]] || no_allow+=("$p"); done
if printf '%s\n' "${applied[@]}" | grep -q '^IPAddressDeny='; then
  rm -rf "$tmp/state/"*
  for i in "${!robots[@]}"; do start "${robots[$i]}" "${backends[$i]}" "${no_allow[@]}" || fail "framed-${robots[$i]} did not start"; done
  sleep 8
  a=$(peers_of sa); c=$(peers_of sb)
  stop_all "${robots[@]}"
  if [ "$a" = 0 ] && [ "$c" = 0 ]; then
    echo "ok: with IPAddressDeny=any and no IPAddressAllow= the daemons find no peer (the filter is live)"
  else
    echo "NOTE: IPAddressDeny= is not enforced by this kernel/manager (peers $a, $c without an allow list): the allow list is untested here"
  fi
fi
echo "OK: systemd_sandbox"
