# Parameters of the gough_dk node (executable dk_node):
#   ros2 run gough_dk_ros dk_node --ros-args --params-file config/dk_node.yaml
# Every value below is the default; see the README's parameter table.
# Doubles must be written with a decimal point (1.0, not 1): ROS parameters
# are typed and an integer is refused for a double parameter.
gough_dk:
  ros__parameters:
    robot_file: ""                 # '' = the embedded default robot
    # sensor_error: [5.0e-6, 5.0e-6, 5.0e-6, 5.0e-6, 5.0e-6, 5.0e-6]   # m; unset = the robot file's
    leg_names: [leg1, leg2, leg3, leg4, leg5, leg6]
    input_mode: joint_state        # joint_state | per_leg_joint_state | per_leg_float64
    per_leg_topics: [leg1/joint_states, leg2/joint_states, leg3/joint_states,
                     leg4/joint_states, leg5/joint_states, leg6/joint_states]
    legs_queue_depth: 1            # 1 = always solve the newest sample (skip, never queue)
    sync_tolerance_s: 0.001        # s, per-leg modes only
    max_linear_velocity: 0.5       # m/s
    max_angular_velocity: 1.0      # rad/s
    linear_margin: 0.001           # m
    angular_margin: 0.002          # rad
    # Start/reset pose (x y z qx qy qz qw). Unset: relocalise with solve_all,
    # which resumes only on exactly one certified solution after the filters
    # (above_base, joint_limits). The default robot's joint cone (0.27 rad)
    # is chosen so that this holds over its workspace; with a robot whose
    # cones admit several assembly modes, give an initial pose.
    # initial_pose: [0.0, 0.0, 0.512414, 0.0, 0.0, 0.0, 1.0]
    time_budget_s: 0.004           # s per sample; not decided in time = dropped (a soft cause)
    max_uncertified_s: 0.02        # s without a certified sample before the stop is published
    auto_recover: true             # soft stops (time alone) come back by themselves, with a proof
    recovery_radius_m: 0.1         # m: recovery by certify up to this ball, by solve_all beyond
    max_future_s: 0.1              # s a stamp may be ahead of the node's clock
    relocalise_budget_s: 10.0      # s
    initial_pose_linear_radius: 0.005  # m: the ball around initial_pose (it must hold a calibrated file's region)
    initial_pose_angular_radius: 0.05  # rad
    frame_id: base
    child_frame_id: platform
    above_base: true
    joint_limits: true
    diagnostics_period_s: 0.5      # s
    publish_pose: true             # PoseStamped of each certified sample
    publish_pose_with_bounds: true # the certified bounds, as covariance
    publish_marker: true           # RViz cube of the position bounds
    marker_period_s: 0.1           # s between two markers; 0 = every certified sample
    # Real-time process (each applied at start with a log line; refused = a warning):
    rt_priority: 0                 # SCHED_FIFO priority 1..99 of every thread; 0 = normal scheduler
    # cpu_affinity: [1]            # CPUs the node may run on; unset = all
    lock_memory: false             # mlockall(MCL_CURRENT | MCL_FUTURE)
