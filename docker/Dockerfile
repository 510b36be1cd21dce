# framed in a container, from Debian bookworm packages: a build stage compiles FRAME and
# makes its Debian package (cpack, the same .deb as on a robot); the runtime stage installs
# that package, whose dependencies dpkg-shlibdeps computed from the binaries.
#   docker build -f docker/Dockerfile -t frame .
#   docker run --rm --network host -v $PWD/robot1.yaml:/etc/frame/frame.yaml:ro frame
# Without a registry (scripts/container.sh): BASE is a bookworm rootfs made by debootstrap
# and `podman import`ed, e.g. --build-arg BASE=localhost/frame-base:bookworm.
# docker/compose.yaml runs the three-robot example swarm.
ARG BASE=debian:bookworm
FROM ${BASE} AS build
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential cmake pkg-config ca-certificates \
      libeigen3-dev libpcl-dev libnanoflann-dev libyaml-cpp-dev \
      libfastrtps-dev fastddsgen cyclonedds-dev cyclonedds-tools \
      libcli11-dev libspdlog-dev nlohmann-json3-dev libsystemd-dev libtbb-dev libpng-dev \
      help2man dpkg-dev file \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
# .dockerignore keeps build trees, .git and data out of the context.
COPY . .
RUN cmake -S . -B /build -DCMAKE_BUILD_TYPE=Release -DFRAME_BUILD_TESTS=OFF -DFRAME_BUILD_BENCH=OFF \
    && cmake --build /build -j"$(nproc)" \
    && cd /build && cpack -G DEB && mkdir /out && mv /build/frame_*.deb /out/

FROM ${BASE}
COPY --from=build /out/ /tmp/deb/
# The package brings framed (/usr/sbin), frame, the man pages, defaults and examples
# (/usr/share/frame) and the schema; apt resolves its Depends: to bookworm's libraries.
# No systemd in a container: a fixed system user instead of the unit's DynamicUser, and the
# examples' state directories made here, so that compose's named volumes inherit the owner.
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends /tmp/deb/frame_*.deb \
    && rm -rf /var/lib/apt/lists/* /tmp/deb \
    && useradd --system --home-dir /var/lib/frame --create-home frame \
    && install -d -o frame -g frame /var/lib/frame/robot1 /var/lib/frame/robot2 /var/lib/frame/robot3
COPY docker/hold-on-bad-config.sh /usr/local/libexec/frame/hold-on-bad-config
USER frame
VOLUME /var/lib/frame
# Healthy = framed is alive and serving: it rewrites state_dir/results.json every 2 s (its
# `stamp`), so a results.json under /var/lib/frame newer than 20 s. A config whose state_dir
# is elsewhere needs its own HEALTHCHECK.
HEALTHCHECK --interval=15s --timeout=5s --start-period=30s --retries=3 \
  CMD find /var/lib/frame -name results.json -newermt '20 seconds ago' | grep -q .
# framed handles SIGTERM (docker stop) and exits within 2 s.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/sbin/framed"]
# One container = one robot: mount its config at /etc/frame/frame.yaml. Without it framed
# exits 2 at once, naming the missing file (the image holds no robot's config to guess).
CMD ["--config", "/etc/frame/frame.yaml"]
