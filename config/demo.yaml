# Velocity limits matched to sim_legs' default trajectories (+-1 cm, +-3 deg,
# periods of a few seconds: under 0.05 m/s and 0.15 rad/s), with margin.
# Used by scripts/demo and scripts/bench_ros.py --demo.
#
# On a real robot, set the robot's true maximum velocities: if the platform
# moves faster than these, the ball can miss the true pose. The smaller the
# limits, the smaller the ball, and the longer the certified fast path (no
# search) holds when samples are skipped.
gough_dk:
  ros__parameters:
    max_linear_velocity: 0.1       # m/s
    max_angular_velocity: 0.3      # rad/s
