#!/usr/bin/env bash
# Two Fast DDS participants on one host (tests/monitoring_peer publishing 10-keyframe
# descriptor batches, `frame echo` reading them): with network.shared_memory true (the
# default) the samples go over shared memory, no descriptor datagram on lo; with false,
# every batch crosses UDP on lo, where tcpdump (and Wireshark) see it.
#   claim_domains 2 -- monitoring_udp.sh MONITORING_PEER FRAME   (77 = skipped: cannot capture on lo)
set -uo pipefail
PEER=$1 FRAME=$2
command -v tcpdump >/dev/null || { echo "SKIP: no tcpdump"; exit 77; }
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
timeout 3 tcpdump -i lo -c 1 -w /dev/null udp >/dev/null 2>&1; rc=$?
[ $rc -eq 0 ] || [ $rc -eq 124 ] || { echo "SKIP: tcpdump cannot capture on lo here (rc $rc)"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }
# A domain for each run, this test's alone: ctest runs this under tests/claim_domains.
read -r D_shm D_udp _ <<< "${FRAME_TEST_DOMAINS:-}"
[ -n "${D_udp:-}" ] || fail "FRAME_TEST_DOMAINS holds no 2 domains: run under claim_domains 2 -- (ctest does)"

run() {  # run SHM(true|false) DOMAIN -> prints "<samples echoed> <large datagrams>"
  local shm=$1 D=$2 base
  base=$((7400 + 250 * D))
  printf 'network: {domain_id: %d, interfaces: [lo], shared_memory: %s}\n' "$D" "$shm" > "$dir/echo.yaml"
  tcpdump -i lo -nn -q -w "$dir/cap-$shm.pcap" "udp portrange $base-$((base + 249))" 2>/dev/null &
  local tpid=$!
  sleep 1
  local flag; [ "$shm" = true ] && flag=1 || flag=0
  # The peer publishes until its stdin closes (12 s, 40 batches) and the echo stops at 20:
  # a reader that discovers the writer late (a loaded machine: seconds) still sees 20.
  ( sleep 12 ) | "$PEER" fastdds "$D" "$flag" robot-u 300 0 > /dev/null &
  local ppid=$!
  timeout 20 "$FRAME" echo descriptors --config "$dir/echo.yaml" --count 20 --timeout 15 > "$dir/echo-$shm.jsonl" 2>/dev/null
  kill "$ppid" 2>/dev/null; wait "$ppid" 2>/dev/null
  sleep 1; kill "$tpid"; wait "$tpid" 2>/dev/null
  local n big
  n=$(grep -c '"robot":"robot-u"' "$dir/echo-$shm.jsonl")
  # A 10-keyframe batch is ~1.2 KB of CDR (108 B a keyframe): one datagram > 1000 bytes on
  # lo, larger than every discovery and heartbeat datagram of these two participants.
  big=$(tcpdump -r "$dir/cap-$shm.pcap" -nn -q 2>/dev/null | grep -oE 'length [0-9]+' | awk '$2 > 1000' | wc -l)
  echo "$n $big"
}

read -r n_shm big_shm < <(run true "$D_shm")
echo "shared_memory true:  $n_shm batches echoed, $big_shm descriptor-sized datagrams on lo"
read -r n_udp big_udp < <(run false "$D_udp")
echo "shared_memory false: $n_udp batches echoed, $big_udp descriptor-sized datagrams on lo"
[ "$n_shm" -eq 20 ] || fail "shared memory on: $n_shm of 20 batches echoed"
[ "$n_udp" -eq 20 ] || fail "shared memory off: $n_udp of 20 batches echoed"
[ "$big_shm" -eq 0 ] || fail "shared memory on: $big_shm descriptor datagrams on lo (expected none: SHM)"
[ "$big_udp" -ge 20 ] || fail "shared memory off: $big_udp descriptor datagrams on lo (expected >= 20)"
if command -v tshark >/dev/null; then
  # The README's command lines: topics and QoS from the discovery data of the capture.
  topics=$(tshark -r "$dir/cap-false.pcap" -Y rtps.param.topicName -T fields -e rtps.param.topicName 2>/dev/null | tr "," "\n" | sort -u | grep -c "^frame/")
  echo "tshark: $topics FRAME topics named in the capture's discovery data"
  [ "$topics" -ge 6 ] || fail "tshark lists $topics FRAME topics (expected 6)"
fi
echo "ok"
