#!/usr/bin/env bash
# The README's test command: set-up, build, then every test (ctest). Tests that need the
# real data in ../shared/data skip with a message when it is absent.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bash "$root/scripts/build.sh"
cd "$root/build"
ctest --output-on-failure -j"$(nproc)" "$@"
