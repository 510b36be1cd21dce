#!/usr/bin/env bash
# On demand, not in CI (it takes minutes): builds docker/Dockerfile for real on a machine
# with no container registry, only Debian's package mirror, and checks the image runs.
#   1. a Debian bookworm base: debootstrap --variant=minbase, then `podman import`;
#   2. podman build --isolation=chroot of docker/Dockerfile FROM that base (no daemon);
#   3. framed --version, framed --check-config, frame --version and the HEALTHCHECK command,
#      run with chroot into the image's root filesystem (`podman image mount`).
# `podman run` is not used: sandboxes like this one refuse a container's rlimits and cgroups.
# Prints the time of each step. Work files in $FRAME_CONTAINER_WORK (/var/tmp/frame-container).
# Run as root (debootstrap, chroot and podman's root storage need it).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${FRAME_CONTAINER_WORK:-/var/tmp/frame-container}"
mirror="${FRAME_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
base=localhost/frame-base:bookworm
image=localhost/frame:latest
# Shared machines: the build yields to interactive work (nice 10; at 19 a loaded 2-core
# machine starved podman's layer commit to 1 MB/s).
renice -n 10 $$ >/dev/null

step_t0=0
step() { step_t0=$(date +%s); echo "== $*"; }
done_step() { echo "== $1: $(( $(date +%s) - step_t0 )) s"; }

[ "$(id -u)" -eq 0 ] || { echo "container.sh: run as root" >&2; exit 2; }

mkdir -p "$work"
step "packages: debootstrap podman"
missing=()
for p in debootstrap podman; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    -o DPkg::Lock::Timeout=600 "${missing[@]}" > "$work/apt.log" 2>&1 || { tail -20 "$work/apt.log"; exit 1; }
fi
done_step "packages"

mkdir -p "$work"
if [ "${FRAME_CONTAINER_REBASE:-0}" = 1 ] || ! podman image exists "$base"; then
  step "debootstrap --variant=minbase bookworm"
  rm -rf "$work/rootfs"
  debootstrap --variant=minbase bookworm "$work/rootfs" "$mirror" > "$work/debootstrap.log" 2>&1 \
    || { tail -20 "$work/debootstrap.log"; exit 1; }
  # What a base image carries: no package cache, no lists (the Dockerfile runs apt-get update).
  rm -rf "$work/rootfs/var/cache/apt/archives/"*.deb "$work/rootfs/var/lib/apt/lists/"*
  done_step "debootstrap"

  step "podman import $base"
  tar -C "$work/rootfs" --numeric-owner -c . | podman import --change 'CMD ["/bin/bash"]' - "$base" >/dev/null
  rm -rf "$work/rootfs"
  done_step "import"
else
  echo "== base $base exists (FRAME_CONTAINER_REBASE=1 to remake it)"
fi

step "podman build --isolation=chroot docker/Dockerfile"
# --format docker keeps HEALTHCHECK (the OCI image format has no such field).
podman build --isolation=chroot --format docker --pull=never --build-arg BASE="$base" \
  -f "$root/docker/Dockerfile" -t "$image" "$root" > "$work/build.log" 2>&1 \
  || { tail -40 "$work/build.log"; exit 1; }
done_step "build"
podman image inspect --format '{{.Size}}' "$image" | awk '{printf "== image size %.0f MB\n", $1/1e6}'

step "checks: chroot into a copy of the image's root filesystem"
# A copy: the checks write a state directory, and the mounted image must stay as built.
rm -rf "$work/root"
mnt=$(podman image mount "$image")
mkdir -p "$work/root"
cp -a "$mnt/." "$work/root/"
podman image unmount "$image" >/dev/null
mnt="$work/root"
trap 'umount "$mnt/proc" 2>/dev/null || true' EXIT
ok=1
check() {  # check NAME EXPECTED_RC COMMAND...
  local name="$1" want="$2"; shift 2
  local rc=0
  chroot "$mnt" "$@" > "$work/$name.out" 2>&1 || rc=$?
  if [ "$rc" -eq "$want" ]; then echo "ok   $name (exit $rc): $(head -1 "$work/$name.out")"
  else echo "FAIL $name: exit $rc, expected $want"; cat "$work/$name.out"; ok=0; fi
}
check framed-version 0 /usr/sbin/framed --version
check frame-version 0 /usr/bin/frame --version
check check-config 0 /usr/sbin/framed --config /usr/share/frame/defaults.yaml --check-config
# The image's CMD with no config mounted: exit 2 naming the file, at once.
check no-config 2 /usr/sbin/framed --config /etc/frame/frame.yaml
grep -q /etc/frame/frame.yaml "$work/no-config.out" || { echo "FAIL no-config: the message does not name the file"; ok=0; }
check man-page 0 /bin/sh -c 'test -s /usr/share/man/man8/framed.8.gz && test -s /usr/share/man/man1/frame.1.gz'
# The HEALTHCHECK: unhealthy with no fresh results.json, healthy while a daemon writes one
# (in-process transport: nothing on the network; /proc for framed's re-exec).
hc="find /var/lib/frame -name results.json -newermt '20 seconds ago' | grep -q ."
mount -t proc proc "$mnt/proc"
rm -rf "$mnt/var/lib/frame/hc"
check health-before 1 /bin/sh -c "$hc"
chroot "$mnt" /usr/sbin/framed --config /usr/share/frame/defaults.yaml --backend inproc \
  --state-dir /var/lib/frame/hc --run-for 6 > "$work/framed-run.out" 2>&1 &
sleep 4
check health-running 0 /bin/sh -c "$hc"
wait || { echo "FAIL framed --run-for 6 in the image:"; cat "$work/framed-run.out"; ok=0; }
umount "$mnt/proc"
rm -rf "$work/root"
done_step "checks"
[ "$ok" = 1 ] && echo "container.sh: image $image built and checked" || { echo "container.sh: checks failed"; exit 1; }
