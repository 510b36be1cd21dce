# framed next to LIO-SAM (ros2 branch): LIO-SAM publishes each deskewed scan registered in
# its odometry frame ("odom") on lio_sam/mapping/cloud_registered_raw, and the optimised
# pose of that scan on lio_sam/mapping/odometry (nav_msgs/Odometry), both stamped with the
# scan's time. (lio_sam/mapping/cloud_registered is the feature cloud only: fewer points,
# fewer walls for the descriptor; prefer the raw one.) framed pairs them by stamp, keeps a
# keyframe every metre or 15 deg, brings it back to the sensor frame and merges; T12 goes out
# on /tf_static (robot2/map -> peer/map), the map on /frame/map.
# For RViz, also publish "robot2/map -> odom" (identity), or set ros2.map_frame: "odom".
# README "Running next to a ROS 2 SLAM". Only what differs from config/defaults.yaml is here.
robot_id: "robot2"
state_dir: "/var/lib/frame/robot2"

network:
  backend: "cyclonedds"   # FRAME's own topics (frame/*) between the robots
  domain_id: 42
  interfaces: ["lo"]       # loopback; on a real robot name the radio, e.g. ["wlan0"]

input:
  source: "ros2"

ros2:
  enabled: true
  backend: "cyclonedds"
  domain_id: 0             # LIO-SAM's ROS_DOMAIN_ID
  cloud_topic: "/lio_sam/mapping/cloud_registered_raw"
  cloud_reliable: false    # a best-effort reader matches a writer of either reliability
  cloud_frame: "map"       # registered in odom
  pose_topic: "/lio_sam/mapping/odometry"
  pose_type: "odometry"
  pose_reliable: false
  stamp_tolerance_s: 0.005 # both carry the scan's stamp
  keyframe_distance_m: 1.0
  keyframe_angle_deg: 15
  map_frame: "{robot}/map"
  peer_map_frame: "{peer}/map"
  tf_topic: "/tf_static"
  map_topic: "/frame/map"
  map_period_s: 5
