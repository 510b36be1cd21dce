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
echo "omp passive wait: ok"
