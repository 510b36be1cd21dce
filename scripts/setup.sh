#!/usr/bin/env bash
# Installs the Debian bookworm packages FRAME builds against, only those missing.
# Idempotent: a machine that has them all runs no apt command at all.
set -euo pipefail
PKGS=(
  build-essential cmake pkg-config git
  libeigen3-dev libpcl-dev libnanoflann-dev libyaml-cpp-dev
  libfastrtps-dev fastddsgen cyclonedds-dev cyclonedds-tools
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libspdlog-dev nlohmann-json3-dev libsystemd-dev libtbb-dev libpng-dev libzstd-dev
  iproute2 nftables systemd python3
  clang llvm
  linux-perf
  help2man man-db dpkg-dev file
  openssl
  tshark tcpdump
)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PKGS[@]} packages present"
  exit 0
fi
echo "setup: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
