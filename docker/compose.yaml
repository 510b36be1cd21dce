# A three-robot local swarm: config/examples/robot{1,2,3}.yaml, two on Fast DDS and one on
# Cyclone DDS, replaying simulated sequences. Make the sequences first:
#   frame simulate --out ./frame-sim --robots 3 --sensors vlp16,os1-64,vlp16-hires
#   FRAME_SIM=./frame-sim docker compose -f docker/compose.yaml up --build
# Network: host networking and the configs' interfaces: [lo] keep DDS on this machine's
# loopback (nothing leaves it). Results: `frame results --domain 42` on the host, or the
# volumes' results.json. Health: `docker compose ps` (the image's HEALTHCHECK).
name: frame-swarm

x-robot: &robot
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: frame:latest
  network_mode: host
  ipc: host            # Fast DDS shared-memory transport between the containers
  # Back after a crash (exit 1) and after a reboot. A bad config or input (exit 2) would
  # restart forever under any docker policy but `no` (none excludes an exit code), so the
  # entrypoint parks the container on exit 2: up, unhealthy, the reason once in
  # `docker compose logs`, not restarted (docker/hold-on-bad-config.sh).
  restart: unless-stopped
  entrypoint: ["/usr/local/libexec/frame/hold-on-bad-config", "/usr/sbin/framed"]
  stop_grace_period: 5s

services:
  robot1:
    <<: *robot
    command: ["--config", "/etc/frame/robot1.yaml"]
    volumes:
      - ../config/examples:/etc/frame:ro
      - ${FRAME_SIM:-../frame-sim}:/data:ro
      - robot1-state:/var/lib/frame/robot1
  robot2:
    <<: *robot
    command: ["--config", "/etc/frame/robot2.yaml"]
    volumes:
      - ../config/examples:/etc/frame:ro
      - ${FRAME_SIM:-../frame-sim}:/data:ro
      - robot2-state:/var/lib/frame/robot2
  robot3:
    <<: *robot
    command: ["--config", "/etc/frame/robot3.yaml"]
    volumes:
      - ../config/examples:/etc/frame:ro
      - ${FRAME_SIM:-../frame-sim}:/data:ro
      - robot3-state:/var/lib/frame/robot3

volumes:
  robot1-state:
  robot2-state:
  robot3-state:
