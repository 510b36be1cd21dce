# FRAME robot configuration: the built-in defaults, every key written out.
# A robot's file only needs the keys it changes (usually robot_id, network.domain_id,
# input). Equal to DaemonConfig{} in config/config.hpp (tests/test_config_parse.cpp checks
# it). Meaning, units and valid ranges: config/SCHEMA.md. Unknown keys are errors.

robot_id: "robot"           # unique in the swarm: letters, digits, '_' and '-'
state_dir: ""               # where results.json is persisted; "" = none. Relative to this file.
log_level: "info"           # trace debug info warn error critical off

network:
  backend: "fastdds"        # fastdds | cyclonedds | inproc (in-process, tests only)
  domain_id: 0              # DDS domain, 0..232
  interfaces: ["lo"]        # loopback only: nothing leaves the machine unless you name a real interface
  peers: []                 # unicast peers ("127.0.0.1" or "host:port"): Cyclone Peers / Fast DDS initial peers
  discovery_server: ""      # Fast DDS discovery server "ip:port"; "" = simple (multicast) discovery
  history_depth: 64         # samples kept per key: bounds the memory of keyed histories
  shared_memory: true       # false: Fast DDS sends every sample over UDP too on one host (Wireshark sees it)

security:                   # DDS Security (README "Securing a swarm"); files from `frame security add-robot`
  enabled: false            # true: authenticated, encrypted, access-controlled; needs every file below
  identity_ca: ""           # swarm CA certificate (PEM) that signs the robots' certificates
  certificate: ""           # this robot's certificate (PEM), subject CN=<robot_id>,O=<swarm>
  private_key: ""           # this robot's private key (PEM, mode 0600)
  permissions_ca: ""        # CA certificate that signed governance and permissions (the swarm CA)
  governance: ""            # S/MIME-signed governance document
  permissions: ""           # S/MIME-signed permissions of this robot

input:
  source: "api"             # replay | dds | api (keyframes pushed by the embedding program) | ros2 (ros2: below)
  sequence: ""              # replay: sequence directory (poses.txt + velodyne/); relative to this file
  rate_hz: 2                # replay: keyframes per second, as if exploring live
  first: 0                  # replay: first keyframe
  last: end                 # replay: one past the last keyframe, or end

ros2:                       # next to a ROS 2 SLAM (README "Running next to a ROS 2 SLAM")
  enabled: false            # run the bridge: tf and map out, keyframes in when input.source is ros2
  backend: "fastdds"        # fastdds | cyclonedds: the bridge's own participant
  domain_id: 0              # the SLAM's ROS_DOMAIN_ID
  cloud_topic: "/cloud_registered"  # sensor_msgs/PointCloud2 (DDS topic rt/cloud_registered)
  cloud_reliable: false     # best-effort reader (matches best-effort and reliable writers)
  cloud_frame: "map"        # map: registered cloud (LIO-SAM, FAST-LIO) | sensor: the pose's child frame
  pose_topic: "/Odometry"   # nav_msgs/Odometry or geometry_msgs/PoseStamped
  pose_type: "odometry"     # odometry | pose_stamped
  pose_reliable: false
  stamp_tolerance_s: 0.01   # a cloud and a pose pair when their header.stamp differ by at most this (s)
  keyframe_distance_m: 1    # a paired cloud is a keyframe when moved this far (m)
  keyframe_angle_deg: 15    # or turned this much (deg) since the last keyframe
  max_cloud_points: 4194304 # a cloud claiming more points is dropped
  map_frame: "{robot}/map"  # this robot's map frame: tf parent and the map's frame_id
  peer_map_frame: "{peer}/map"  # a peer's map frame: tf child
  tf_topic: "/tf_static"    # T12 as TFMessage, reliable, transient-local, keep-last 1; "" = off
  map_topic: "/frame/map"   # the own map as PointCloud2; "" = off
  map_period_s: 5           # published this often (s)
  map_voxel_m: 0.5          # thinned to this voxel (m)

daemon:
  map_voxel_m: 0.1          # voxel of the accumulated own map (m)
  batch_size: 10            # keyframe descriptors per DescriptorBatch
  batch_period_s: 1         # a partial batch is published after this long (s)
  status_period_s: 1        # heartbeat period (s)
  peer_timeout_s: 10        # a peer silent this long is reported lost (s)
  min_keyframes: 5          # keyframes both robots need before a first merge
  remerge_growth: 0.25      # merge again when either map grew by this fraction (keyframes)
  submap_timeout_s: 2       # one attempt of a sphere request (s)
  submap_retries: 2         # attempts after the first one
  submap_max_points: 200000 # a sphere reply is bounded: larger spheres are voxel-thinned
  submap_voxel_m: 0         # replies are thinned to this voxel (m); 0 = sphere.voxel_m
  compose: true             # publish transforms composed through a third robot
  retry_unanswered_s: 10    # a merge whose peer answered no sphere is retried after this long (s)
  refresh_s: 10             # with no merged result yet, merge again after this long (s)
  merge_workers: 2          # merges with different peers run at once
  max_sphere_radius_m: 30   # sphere requests are clamped to this radius (m)
  sphere_queue_per_requester: 4 # sphere requests queued per requester (the oldest makes room)

swarm:
  robots: []                # allow-list of robot ids; [] = any well-formed id

descriptor:
  backend: "fourier"        # descriptor backend: every robot of a swarm must use the same
  sectors: 120              # azimuth bins of the range image (<= 128)
  rows: 16                  # elevation bins of the band (1 deg each)
  band_deg: 10              # the levelled band every sensor sees: [max(-band_deg, band_floor_deg), band_deg]
  band_floor_deg: -6        # keeps the band above the ground's grazing returns
  max_range_m: 60
  min_range_m: 0.8

candidates:
  neighbors_per_query: 12   # own neighbours looked up per peer descriptor
  max_candidates: 12        # candidate pairs kept after spreading
  min_separation_m: 5       # two candidates closer than this in both maps are one place
  yaw_hypotheses: 2         # yaw peaks of w tried per pair (a tunnel looks alike both ways)

sphere:
  r: 10                     # sphere radius around each matched keyframe (m)
  voxel_m: 0.25             # downsampling of both spheres before registration (m)
  refine_r: 25              # final refinement of the accepted T12 on larger spheres (m); 0 = off
  refine_voxel_m: 0.5       # their downsampling (m)

coarse:
  search_xy_m: 8            # translation search half-width around T0 (m)
  search_z_m: 1.5
  yaw_search_deg: 20        # yaw search half-width around the descriptor's yaw
  yaw_step_deg: 2           # at the coarsest level; each finer level halves it
  voxel_m: 0.5              # occupancy voxel of the coarsest level (m); each finer level halves it
  levels: 2
  support_m: 2              # a source point in target-free space near target data costs as much as a hit earns
  candidates: 6             # peaks of the coarsest level refined at the finer ones
  max_source_points: 1500   # source points scored per hypothesis at the finest level
  threads: 0                # 0 = OpenMP default

gicp:
  k_neighbors: 20
  plane_eps: 0.001          # covariance eigenvalues become (eps, 1, 1)
  max_correspondence_m: 1
  max_iterations: 20
  rotation_eps_rad: 0.0001
  translation_eps_m: 0.001
  threads: 0                # 0 = OpenMP default

verify:
  max_refined: 12           # candidates refined with GICP, at most
  settle_support: 1         # stop refining once this many agree and none disagrees
  min_support: 1            # independent candidates that must agree with the winner (0 = thresholds alone)
  max_rmse_m: 0.35
  min_inlier_ratio: 0.45    # over the common volume of the two spheres
  inlier_m: 0.3             # a peer point with an own point this close is an inlier (m)
  max_surface_rms_m: 0.05   # inliers' RMS distance to the own surface: the fine-scale fit (m)
  surface_noise_factor: 1.6 # ... or this many times the thicker surface there (own or peer), if more
  blurred_surface_bend_share: 0.35  # over it, no wrong place when the patches' mean offsets are at most this share of the RMS (0 = off)
  blurred_surface_max_factor: 1.5   # ... and the RMS at most this many times the limit
  min_eigenvalue: 0.9       # per inlier: rejects degenerate (tunnel-axis) alignments
  agree_translation_m: 0.5  # two independent candidates must agree this well
  agree_rotation_deg: 2
  bend_m_per_m: 0.02        # drifted maps bend: agreement widens this much a metre between the fits' sites
  bend_deg_per_m: 0         # ... the rotation does not (verify.hpp: measured)
  max_bend_m: 0.5           # ... capped
  max_bend_deg: 2
  independent_m: 5
  look_alike_independent_m: 10     # ... where the own map repeats the place: peer keyframes this far apart
  look_alike_independence: false   # ... used at all (on: no wrong corridor merge, but mine recall lost)
  confirmations: 2                 # predicted spheres that may back a lone passing candidate
  confirm_lead_eigenvalue: 3       # a confirmation in a tunnel counts for a lead conditioned this well
  confirm_lead_inlier_ratio: 0.9   # ... and explains this much of its common volume (from the sparser side)
  confirm_lead_fit_score: 0.66     # ... and fits it this tightly (fit_score: inliers less the RMSE share)
  confirm_lead_axis: true          # ... the eigenvalue taken along the axis the confirmation leaves free
  confirm_lead_sparse_side: true   # ... inliers and fit score from the side with fewer points there
  confirm_sparse_side: true        # a conditioned confirmation's RMSE and inliers from the side with fewer points there
  confirm_sparse_surface_inlier_ratio: 0.9  # ... its surface too where it explains this much from there (and is no slide)
  confirm_min_look_alike_q: 0.45   # ... and only where the own map has no look-alike of the place (q distance)
  peer_look_alike: false           # ... and the peer map too (off: costs balm recall)
  peer_look_alike_independence: false  # where both maps repeat the place: peer sites look_alike_independent_m apart
  peer_look_alike_silent_own: false    # the peer gate stands in for an own map too small to show a look-alike
  path_clearance_m: 0.2            # the peer path under T12 keeps this clear of own points (m)
  max_path_collisions: 2           # ... save this many samples (a wall crossing is 3-4)
  path_grazes: true                # ... not counting grazes: collisions the bend allowance moves off (drifted maps bend)
  path_graze_window_m: 1           # ... the path this far either side moved as one piece (m)
  context: true                    # rivals: fit each contested lead on the refinement's wider spheres; a rival they explain worse and hold far less is no rival
  wide_conditioning: true          # a fit failing only min_eigenvalue where the own map has no look-alike: conditioned and held by the context spheres, it passes (waiver wide_conditioned)
  wide_search: true                # a fit failing min_eigenvalue (and perhaps the path) where neither map has a look-alike of its place: searched again on the context spheres, then carried there as wide_conditioning carries it
