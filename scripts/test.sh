#!/usr/bin/env bash
# The README's test command: set-up, build (./build and the fuzz targets in ./build-fuzz),
# then every test (ctest), the short fuzz run among them. Tests that need the
# real data in ../shared/data skip with a message when it is absent.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bash "$root/scripts/build.sh"
# The libFuzzer targets (./build-fuzz, clang): ctest's fuzz_short runs them ~30 s in all.
bash "$root/scripts/fuzz.sh" --build-only
cd "$root/build"
# ctest runs one test a core; OpenMP workers that spin while waiting would take the core of
# the test beside them (GICP and the offset search use OpenMP).
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-passive}"
ctest --output-on-failure -j"$(nproc)" "$@"
