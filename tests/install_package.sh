#!/usr/bin/env bash
# ctest install_package: what an operator installs works.
#   1. `cmake --install --prefix P` puts every file in its FHS place, and the unit it installs
#      names P's framed (not /usr/sbin/framed that is not there).
#   2. `cpack -G DEB` makes the package: Depends: from dpkg-shlibdeps (both DDS vendors' libs, no PCL),
#      no maintainer scripts (installing creates nothing; the unit's StateDirectory does).
#   3. `dpkg -x` into a scratch root: `systemd-analyze verify --root=ROOT` on the instantiated
#      unit passes, with framed(8) found in the root (MANPATH=ROOT/usr/share/man); and fails
#      without the man page and without the binary (the check is live).
#   4. The extracted framed and frame run: --version, --check-config of the shipped defaults.
# Usage: install_package.sh BUILD_DIR VERSION. Exit 77 (skipped) without cpack/dpkg/systemd-analyze.
set -euo pipefail
build="$1"; version="$2"
for tool in cpack dpkg-deb dpkg-shlibdeps systemd-analyze man; do
  command -v "$tool" >/dev/null || { echo "SKIP: $tool not found (scripts/setup.sh installs it)"; exit 77; }
done
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

# ---- 1. cmake --install to a prefix
prefix="$tmp/prefix"
cmake --install "$build" --prefix "$prefix" > "$tmp/install.log" 2>&1 || { cat "$tmp/install.log"; fail "cmake --install"; }
for f in sbin/framed bin/frame libexec/frame/frame-net lib/systemd/system/framed@.service share/frame/defaults.yaml \
         share/frame/examples/robot1.yaml share/doc/frame/SCHEMA.md \
         share/man/man8/framed.8.gz share/man/man1/frame.1.gz; do
  [ -s "$prefix/$f" ] || fail "cmake --install: $f missing"
done
grep -qx "ExecStart=$prefix/sbin/framed --config /etc/frame/%i.yaml --state-dir /var/lib/frame/%i" \
  "$prefix/lib/systemd/system/framed@.service" || fail "the unit installed to $prefix does not start $prefix/sbin/framed"
echo "ok: cmake --install --prefix (unit ExecStart=$prefix/sbin/framed)"

# ---- 2. the package
cpack -G DEB -B "$tmp/pkg" --config "$build/CPackConfig.cmake" > "$tmp/cpack.log" 2>&1 || { cat "$tmp/cpack.log"; fail "cpack -G DEB"; }
deb="$tmp/pkg/frame_${version}_$(dpkg --print-architecture).deb"
[ -s "$deb" ] || { ls -l "$tmp/pkg"; fail "no $deb"; }
depends=$(dpkg-deb -f "$deb" Depends)
echo "Depends: $depends"
for lib in libfastrtps2.9 libddsc0debian libyaml-cpp0.7 libsystemd0; do
  echo "$depends" | grep -q "\b$lib\b" || fail "Depends: lacks $lib (dpkg-shlibdeps did not run?)"
done
# The packaged programs read and write their clouds themselves: PCL (and VTK, Qt, OpenNI
# behind it) is no run-time dependency of an installed robot.
if echo "$depends" | grep -q "libpcl"; then fail "Depends: names a PCL library: $depends"; fi
scripts=$(dpkg-deb --ctrl-tarfile "$deb" | tar -t | grep -Ev '^\./$|^\./(control|md5sums)$' || true)
[ -z "$scripts" ] || fail "the package has maintainer scripts or conffiles: $scripts"
if dpkg-deb -c "$deb" | awk '{print $6}' | grep -Ev '^\./usr/' | grep -q .; then
  fail "the package installs outside /usr: $(dpkg-deb -c "$deb" | awk '{print $6}' | grep -Ev '^\./usr/' | head -3)"
fi
echo "ok: $(basename "$deb"), $(stat -c %s "$deb") bytes, no maintainer scripts, only /usr"

# ---- 3. extracted into a scratch root: systemd-analyze verify
root="$tmp/root"
dpkg -x "$deb" "$root"
# The robot's own systemd units (sysinit.target, network-online.target, ...) that the unit's
# dependencies name: the host's, where a robot has them, outside the package's /usr/lib.
mkdir -p "$root/lib/systemd"
cp -a /lib/systemd/system "$root/lib/systemd/"
verify() {  # verify MANPATH: output of systemd-analyze verify of framed@robot1.service in $root
  MANPATH="$1" systemd-analyze verify --root="$root" framed@robot1.service 2>&1
}
out=$(verify "$root/usr/share/man") || { echo "$out"; fail "systemd-analyze verify --root=$root"; }
[ -z "$out" ] || { echo "$out"; fail "systemd-analyze verify warned"; }
echo "ok: systemd-analyze verify --root (man page framed(8) and /usr/sbin/framed found in the root)"
mkdir -p "$tmp/noman"
out=$(verify "$tmp/noman") && fail "verify passed with no man page: the man check is not live"
echo "$out" | grep -q "man framed(8)" || { echo "$out"; fail "verify without the man page failed for another reason"; }
mv "$root/usr/sbin/framed" "$tmp/framed.moved"
out=$(verify "$root/usr/share/man") && fail "verify passed with no framed in the root: it looked outside the root"
mv "$tmp/framed.moved" "$root/usr/sbin/framed"
echo "ok: verify fails without the man page and without the binary"
man -l "$root/usr/share/man/man8/framed.8.gz" 2>/dev/null > "$tmp/framed.8.txt"
for want in "EXIT STATUS" "--check-config" "/etc/frame/NAME.yaml"; do
  grep -q -- "$want" "$tmp/framed.8.txt" || fail "framed(8) lacks '$want'"
done
man -l "$root/usr/share/man/man1/frame.1.gz" 2>/dev/null > "$tmp/frame.1.txt"
for want in "EXIT STATUS" "frame merge" "frame export" "no overlap"; do
  grep -q -- "$want" "$tmp/frame.1.txt" || fail "frame(1) lacks '$want'"
done
echo "ok: framed(8) and frame(1) render, with exit status and every subcommand"

# ---- 4. the extracted binaries run (the host's libraries: the package's Depends)
v=$("$root/usr/sbin/framed" --version) || fail "extracted framed --version exits $?"
[ "$v" = "framed $version" ] || fail "extracted framed --version says '$v', expected 'framed $version'"
v=$("$root/usr/bin/frame" --version) || fail "extracted frame --version exits $?"
[ "$v" = "frame $version" ] || fail "extracted frame --version says '$v'"
"$root/usr/sbin/framed" --config "$root/usr/share/frame/defaults.yaml" --check-config > /dev/null \
  || fail "extracted framed --check-config of the shipped defaults.yaml exits $?"
# The swarm commands run in frame-net, installed under libexec and found by frame there.
"$root/usr/bin/frame" peers --help | grep -q -- "--domain" || fail "extracted frame peers --help: no frame-net?"
"$root/usr/bin/frame" echo --help | grep -q -- "--count" || fail "extracted frame echo --help: no frame-net?"
echo "ok: extracted framed/frame --version = $version, --check-config of defaults.yaml, frame's swarm commands"
echo "OK: install_package"
