#!/usr/bin/env bash
# ctest: systemd/framed@.service, instantiated, with ExecStart pointed at the built framed:
#   - `systemd-analyze verify` reports nothing (the man page is checked by install_package,
#     on the installed unit with framed(8) present);
#   - `systemd-analyze security --offline=yes`: the exposure stays at or below MAX_EXPOSURE,
#     the figure the unit's hardening reaches (1.0; the unit before PrivateDevices=,
#     IPAddressDeny= and the @privileged/@resources filter: 1.9). A weakened unit fails.
# Exit 77 (skipped) when systemd-analyze is not installed.
set -euo pipefail
unit_src="$1"; framed="$(realpath "$2")"
MAX_EXPOSURE=1.0
if ! command -v systemd-analyze >/dev/null 2>&1; then
  echo "SKIP: systemd-analyze not found (install the systemd package to verify the unit)"
  exit 77
fi
[ -x "$framed" ] || { echo "FAIL: $framed is not built"; exit 1; }
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
grep -q '^ExecStart=/usr/sbin/framed ' "$unit_src" || { echo "FAIL: ExecStart is not /usr/sbin/framed (where the package installs it)"; exit 1; }
sed "s#/usr/sbin/framed#$framed#g" "$unit_src" > "$dir/framed@ctest.service"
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
echo "ok: framed@.service verified"

sec=$(cd "$dir" && systemd-analyze security --offline=yes "$dir/framed@ctest.service" 2>&1) || true
exposure=$(echo "$sec" | sed -n 's/.*Overall exposure level for framed@ctest.service: \([0-9.]*\).*/\1/p')
[ -n "$exposure" ] || { echo "$sec" | tail -5; echo "FAIL: no exposure figure from systemd-analyze security"; exit 1; }
echo "$sec" | grep '✗' || true
echo "exposure $exposure (at most $MAX_EXPOSURE)"
awk -v e="$exposure" -v m="$MAX_EXPOSURE" 'BEGIN { exit !(e <= m) }' \
  || { echo "FAIL: systemd-analyze security exposure $exposure > $MAX_EXPOSURE: the unit lost hardening"; exit 1; }
echo "OK: framed@.service verified, exposure $exposure"
