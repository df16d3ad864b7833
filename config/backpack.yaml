# Parameters of the unav_ros runtime on the backpack (Jetson AGX Xavier, USB camera,
# bone-conduction headset). Start each node with
#   ros2 run unav_ros <node> --ros-args --params-file <share>/unav_ros/config/backpack.yaml
# (add `-r __ns:=/backpack` before --params-file to start it in a namespace), or all five with
#   ros2 launch unav_ros backpack.launch.py [namespace:=backpack] [map_dir:=...]
# The keys /**/<node> match the node in any namespace.
# Paths: edit map_dir (localizer, planner and voice nodes) to the building's map directory
# (`unav map build`); the launch file sets it from its map_dir argument instead.
/**/camera_node:
  ros__parameters:
    device: /dev/video0          # or a video file / image folder for bag-less tests
    width: 640
    height: 360
    fps: 30.0
    fourcc: MJPG
    frame_id: camera_optical     # images and camera_info: the optical frame (REP-103)
    publish_rate: 10.0           # the localizer keeps only the newest frame anyway
    reconnect_interval: 2.0
    loop: false
    # static TF base_link -> camera -> camera_optical (tf2_ros): the camera's mount
    camera_frame: camera
    base_frame: base_link
    camera_height_m: 1.45        # above the floor (the simulator's walking camera)
    camera_pitch_deg: 0.0        # positive: looking down
    camera_roll_deg: 0.0
    publish_tf: true
    # camera_info: a calibration (file:///... or a path, camera_calibration_parsers YAML);
    # '' = the focal length the localizer learned, else uncalibrated
    camera_info_url: ''

/**/localizer_node:
  ros__parameters:
    map_dir: /home/unav/maps/building
    max_rate: 2.0                # localizations per second
    camera_timeout: 3.0          # seconds without images before "no camera images"
    use_compressed: false
    top_k: 10
    min_matches: 75
    fallback_matches: 30
    k_step: 10
    k_max: 30
    pnp_sure_inliers: 150        # a pose with fewer inliers: the next 10 candidates are tried too
    matcher: mnn                 # query matching ('' = the matcher that built the landmarks)
    position_rule: auto          # PnP when within pnp_max_disagreement_m of the paper's average
    pnp_max_disagreement_m: 5.0
    triangulate_matches: true    # 3D points for query matches seen by two reference views
    refine_local_map: false      # guided matching against the map's landmarks (experimental)
    min_fov_deg: 30.0            # plausible camera field of view (PnP focal sanity check)
    max_fov_deg: 130.0
    # Model runtime, e.g. '{"runtime": "onnxruntime", "providers": ["CUDAExecutionProvider",
    # "CPUExecutionProvider"]}' or '{"device": "cuda"}' on the Jetson; '{}' = CPU torch.
    extractor_conf: '{}'
    matcher_conf: '{}'
    global_conf: '{}'
    evolution: false
    # The tracker (unav/pose): a particle filter over the fixes (unav/fix) on the floor plan.
    tracking: true
    max_speed_mps: 2.0           # fastest plausible walk
    gate_chi2: 16.27             # a fix farther than this (Mahalanobis^2) is an outlier
    confirm_fixes: 2             # agreeing fixes before a new track is published
    relocalize_fixes: 3          # agreeing outliers in a row that move the track (a jump)
    relocalize_min_s: 2.0        # ... over at least this long
    lost_after_s: 6.0            # no accepted fix this long: the track is dropped
    weak_inlier_share: 0.25      # fewer PnP inliers than 1/4 of the recent median: a weak fix
    weak_gate_chi2: 9.0          # ... used only this close to the track (Mahalanobis^2)
    prior_guided: true           # localize near the tracked pose first (fewer candidates)
    prior_min_views: 2           # ... a guided pose on fewer views: the unguided search checks it
    focal_learn_fixes: 10        # learn the camera's focal length from 10 confident fixes
    focal_store: ''              # '' = $ROS_HOME/unav_ros/focal_lengths.json (per frame_id)
    frame_id: map                # frame of unav/fix, unav/pose and the TF's parent
    base_frame: base_link        # TF map -> base_link from unav/pose (tf2_ros)
    publish_tf: true

/**/planner_node:
  ros__parameters:
    map_dir: /home/unav/maps/building
    units: feet
    destination: ''              # a destination to guide to at start-up (optional)
    arrival_radius_m: 1.5
    off_route_m: 3.0
    repeat_interval_s: 10.0
    failure_streak: 3
    route_comfort_m: 0.6         # routes keep this far from walls where they can (0: taut)
    # how this traveller makes a spoken turn (the literature: 17 deg too far on average,
    # 25 for slight turns, spread 10); steps are chosen to work for it and for an exact turn
    over_rotation_deg: 17.0
    slight_over_rotation_deg: 25.0
    turn_spread_deg: 10.0
    # a step that leaves the camera facing a wall nearer than view_clear_m costs up to
    # view_cost_m of walk (at arm's length the camera localizes worst; 0: off, see README)
    view_clear_m: 1.5
    view_cost_m: 0.0
    map_resolution_m: 0.05       # cell size of the walls grid on unav/map (RViz), metres

/**/speech_node:
  ros__parameters:
    engine: espeak-ng
    voice: en-us
    rate_wpm: 160
    audio_device: default        # the headset's ALSA device, e.g. hw:1,0
    min_repeat_interval: 5.0
    max_queue: 8

/**/voice_node:
  ros__parameters:
    map_dir: /home/unav/maps/building
    audio_device: default        # the headset microphone's ALSA capture device
    trigger: vad                 # vad (voice activity) or ptt (unav/push_to_talk, std_msgs/Bool)
    min_confidence: 0.7
    confirm: announce            # announce, or ask (wait for a spoken "yes")
    units: feet
