#!/usr/bin/env bash
# What the shell tests rely on from tests/claim_domains: FRAME_TEST_DOMAINS names distinct
# domains in 1..230, and their locks are still held here, after the exec, so that another
# process (flock(1) opens the file anew) cannot take them. Bad arguments exit 2.
#   claim_domains 2 -- claim_domains_test.sh CLAIM_DOMAINS
set -uo pipefail
CLAIM=$1
fail() { echo "FAIL: $*"; exit 1; }
command -v flock >/dev/null || { echo "SKIP: no flock(1)"; exit 77; }
read -r a b rest <<< "${FRAME_TEST_DOMAINS:-}"
[ -n "${b:-}" ] && [ -z "${rest:-}" ] || fail "FRAME_TEST_DOMAINS is '${FRAME_TEST_DOMAINS:-}', not two domains"
[ "$a" != "$b" ] || fail "the two claims gave one domain, $a"
for d in "$a" "$b"; do
  [ "$d" -ge 1 ] && [ "$d" -le 230 ] || fail "domain $d is outside 1..230"
  f="${TMPDIR:-/tmp}/frame-test-domains/$d"
  [ -e "$f" ] || fail "no lock file $f"
  if flock -n "$f" true; then fail "another process could take domain $d: its lock did not pass the exec"; fi
done
"$CLAIM" 0 -- true 2>/dev/null; [ $? -eq 2 ] || fail "N = 0 does not exit 2"
"$CLAIM" 1 true 2>/dev/null; [ $? -eq 2 ] || fail "a missing -- does not exit 2"
"$CLAIM" 1 -- /nonexistent/cmd 2>/dev/null; [ $? -eq 127 ] || fail "a command that cannot run does not exit 127"
echo "ok: domains $a $b held across the exec"
