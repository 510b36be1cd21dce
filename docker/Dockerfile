# framed from Debian bookworm packages: a build stage with the -dev packages, a runtime
# stage with only the shared libraries. One container = one robot:
#   docker build -f docker/Dockerfile -t frame .
#   docker run --rm --network host -v $PWD/config/examples:/etc/frame:ro frame --config /etc/frame/robot1.yaml
# (docker/compose.yaml runs the three-robot example swarm.)
FROM debian:bookworm AS build
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential cmake pkg-config git ca-certificates \
      libeigen3-dev libpcl-dev libnanoflann-dev libyaml-cpp-dev \
      libfastrtps-dev fastddsgen cyclonedds-dev cyclonedds-tools \
      libgtest-dev libgmock-dev libbenchmark-dev \
      libcli11-dev libspdlog-dev nlohmann-json3-dev libsystemd-dev libtbb-dev libpng-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B /build -DCMAKE_BUILD_TYPE=Release -DFRAME_BUILD_TESTS=OFF -DFRAME_BUILD_BENCH=OFF \
    && cmake --build /build --target framed frame -j"$(nproc)" \
    && install -D -m 0755 /build/daemon/framed /out/usr/bin/framed \
    && install -D -m 0755 /build/daemon/frame /out/usr/bin/frame \
    && install -D -m 0644 config/defaults.yaml /out/usr/share/frame/defaults.yaml \
    && install -D -m 0644 config/SCHEMA.md /out/usr/share/doc/frame/SCHEMA.md \
    && cp -r config/examples /out/usr/share/frame/examples

FROM debian:bookworm-slim
# The runtime libraries of the -dev packages above (PCL's io/common, both DDS vendors, ...).
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libpcl-io1.13 libpcl-common1.13 libyaml-cpp0.7 libfastrtps2.9 libfastcdr1 libddsc0debian \
      libspdlog1.10 libfmt9 libsystemd0 libpng16-16 libgomp1 libtbb12 \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --home-dir /var/lib/frame --create-home frame \
    && install -d -o frame -g frame /var/lib/frame/robot1 /var/lib/frame/robot2 /var/lib/frame/robot3
COPY --from=build /out/ /
USER frame
VOLUME /var/lib/frame
# framed handles SIGTERM (docker stop) and exits within 2 s.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/bin/framed"]
CMD ["--config", "/usr/share/frame/defaults.yaml"]
