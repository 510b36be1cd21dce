#!/usr/bin/env bash
# ctest: `systemd-analyze verify` on systemd/framed@.service, instantiated, with ExecStart
# pointed at the built framed. Any warning about the unit fails; exit 77 (skipped) when
# systemd-analyze is not installed.
set -euo pipefail
unit_src="$1"; framed="$2"
if ! command -v systemd-analyze >/dev/null 2>&1; then
  echo "SKIP: systemd-analyze not found (install the systemd package to verify the unit)"
  exit 77
fi
[ -x "$framed" ] || { echo "FAIL: $framed is not built"; exit 1; }
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
sed "s#/usr/bin/framed#$framed#g" "$unit_src" > "$dir/framed@ctest.service"
set +e
out=$(systemd-analyze verify --man=no "$dir/framed@ctest.service" 2>&1)
rc=$?
set -e
echo "$out"
# The unit refers to /etc/frame/ctest.yaml only at run time; verify does not read it.
if [ $rc -ne 0 ] || echo "$out" | grep -q "framed@ctest.service"; then
  echo "FAIL: systemd-analyze verify reported problems (rc $rc)"
  exit 1
fi
echo "OK: framed@.service verified"
