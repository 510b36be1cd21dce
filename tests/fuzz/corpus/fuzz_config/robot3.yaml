# Robot 3 of the three-robot example swarm (docker/compose.yaml runs all three).
# Only what differs from config/defaults.yaml is written here.
robot_id: "robot3"
state_dir: "/var/lib/frame/robot3"   # systemd's StateDirectory, the compose volume
log_level: "info"

network:
  backend: "cyclonedds"     # the vendors interoperate over RTPS
  domain_id: 42
  interfaces: ["lo"]      # loopback; on real robots name the radio, e.g. ["wlan0"]

input:
  source: "replay"        # as if exploring live; "dds" for a SLAM bridge on frame/keyframes
  sequence: "/data/robot3"
  rate_hz: 2

sphere:
  r: 12
