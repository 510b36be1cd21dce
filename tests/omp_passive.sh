#!/usr/bin/env bash
# The OpenMP wait policy `frame` and `framed` run with (core/common/thread_policy.hpp): with
# OMP_WAIT_POLICY unset, the process that does the work has idle workers that sleep
# (libgomp's spin count 0), not libgomp's default 300000-round spin; a policy the user set
# is kept. libgomp prints its settings at load with OMP_DISPLAY_ENV=verbose: the last block
# printed is the process that runs.
set -euo pipefail
FRAME=$1
fail() { echo "FAIL: $*" >&2; exit 1; }
last_spin() { grep "GOMP_SPINCOUNT" | tail -1 | sed -E "s/.*'([0-9]+)'.*/\1/"; }

spin=$(env -u OMP_WAIT_POLICY OMP_DISPLAY_ENV=verbose "$FRAME" --version 2>&1 | last_spin)
[ "$spin" = "0" ] || fail "OMP_WAIT_POLICY unset: spin count $spin, expected 0 (passive)"

policy=$(OMP_WAIT_POLICY=active OMP_DISPLAY_ENV=verbose "$FRAME" --version 2>&1 | grep "OMP_WAIT_POLICY" | tail -1)
echo "$policy" | grep -q "ACTIVE" || fail "a user's OMP_WAIT_POLICY=active was not kept: $policy"
# The heap on huge pages (StartEnvironment, `frame` only): the process that runs has
# GLIBC_TUNABLES=glibc.malloc.hugetlb=1 when it was unset, and a user's value is kept. A
# `frame describe` of a directory whose poses file is a FIFO waits in open(): its environment
# is read from /proc while it waits (the re-execution keeps the pid). glibc 2.36 rewrites the
# variable to its first setting once it has parsed it, so the second one frame sets
# (glibc.malloc.arena_max=1) is tests/test_thread_policy.cpp's to check.
environment_of_waiting_frame() {  # args: env(1) arguments before the program
  local dir pid out=""
  dir=$(mktemp -d)
  mkfifo "$dir/poses.txt"
  env "$@" "$FRAME" describe "$dir" >/dev/null 2>&1 &
  pid=$!
  for _ in $(seq 50); do
    out=$(tr '\0' '\n' < "/proc/$pid/environ" 2>/dev/null | grep '^GLIBC_TUNABLES=' || true)
    [ -n "$out" ] && [ "$(readlink "/proc/$pid/exe" 2>/dev/null)" = "$(readlink -f "$FRAME")" ] && break
    sleep 0.1
  done
  kill "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  rm -rf "$dir"
  echo "$out"
}
if [ "$(basename "$FRAME")" = frame ]; then
  got=$(environment_of_waiting_frame -u GLIBC_TUNABLES -u OMP_WAIT_POLICY)
  [ "$got" = "GLIBC_TUNABLES=glibc.malloc.hugetlb=1" ] || fail "GLIBC_TUNABLES unset: the running frame has '$got'"
  got=$(environment_of_waiting_frame -u GLIBC_TUNABLES OMP_WAIT_POLICY=passive)
  [ "$got" = "GLIBC_TUNABLES=glibc.malloc.hugetlb=1" ] || fail "OMP_WAIT_POLICY set, GLIBC_TUNABLES not: '$got'"
  got=$(environment_of_waiting_frame GLIBC_TUNABLES=glibc.malloc.hugetlb=0)
  [ "$got" = "GLIBC_TUNABLES=glibc.malloc.hugetlb=0" ] || fail "a user's GLIBC_TUNABLES was not kept: '$got'"
fi
echo "omp passive wait: ok"
