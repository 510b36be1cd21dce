# framed next to FAST-LIO (ROS 2 port): FAST-LIO publishes every scan registered in its map
# frame ("camera_init") on /cloud_registered, and its pose on /Odometry (nav_msgs/Odometry,
# camera_init -> body), both stamped with the scan's end time. framed pairs them by stamp,
# keeps a keyframe every metre or 15 deg, brings each keyframe back to the body frame and
# merges; it publishes T12 on /tf_static (robot1/map -> peer/map) and its map on /frame/map.
# For RViz, also publish "robot1/map -> camera_init" (identity) with
#   ros2 run tf2_ros static_transform_publisher --frame-id robot1/map --child-frame-id camera_init
# or set ros2.map_frame: "camera_init" (then the peers' frames hang off FAST-LIO's).
# README "Running next to a ROS 2 SLAM". Only what differs from config/defaults.yaml is here.
robot_id: "robot1"
state_dir: "/var/lib/frame/robot1"

network:
  backend: "fastdds"      # FRAME's own topics (frame/*) between the robots
  domain_id: 42
  interfaces: ["lo"]       # loopback; on a real robot name the radio, e.g. ["wlan0"]

input:
  source: "ros2"

ros2:
  enabled: true
  backend: "fastdds"       # either vendor talks to either rmw (rmw_fastrtps, rmw_cyclonedds)
  domain_id: 0             # FAST-LIO's ROS_DOMAIN_ID
  cloud_topic: "/cloud_registered"   # set FAST-LIO's publish.dense_publish_en: true (every point)
  cloud_reliable: false    # best-effort matches FAST-LIO's reliable writers too
  cloud_frame: "map"       # registered in camera_init
  pose_topic: "/Odometry"
  pose_type: "odometry"
  stamp_tolerance_s: 0.005 # both carry the same stamp
  keyframe_distance_m: 1.0
  keyframe_angle_deg: 15
  map_frame: "{robot}/map"
  peer_map_frame: "{peer}/map"
  tf_topic: "/tf_static"
  map_topic: "/frame/map"
  map_period_s: 5
