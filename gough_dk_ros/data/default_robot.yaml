# Default robot of gough_dk_ros: a 6-6 Gough-Stewart platform sized like the
# INRIA left-hand Gough platform (Daney, Papegay & Neumaier, "Interval methods
# for certification of the kinematic calibration of parallel robots", Table I:
# base point (-9.7, 9.1, 0) cm, platform point (-3.0, 7.3, 0) cm, leg 52.25 cm).
#
# Frames: base frame origin at the centre of the base circle, z up; platform
# frame origin at the centre of the platform circle, z along the platform
# normal. All lengths in metres, angles in radians. Coordinates are rounded
# to the micrometre.
#
# Layout (semi-regular hexagons, both in their plane z = 0):
#   base anchors     A_i at 120k -+ 10 deg on a circle of radius 0.133 m:
#                    -10, 10, 110, 130, 230, 250 deg
#   platform anchors b_i at 60 + 120k -+ 10 deg on a circle of radius 0.079 m,
#                    ordered so that leg i reaches the nearest anchor of the
#                    neighbouring platform pair (the classic, non-singular
#                    arrangement): -50, 50, 70, 170, 190, 290 deg
#   Leg i joins base_points[i] to platform_points[i].
#
# Home pose: position (0, 0, 0.512414) m, orientation identity
#   (quaternion x, y, z, w = 0, 0, 0, 1). The height is
#   sqrt(0.52^2 - d^2) with d = 0.0885006 m the horizontal offset of each leg,
#   rounded to the micrometre. Leg lengths at home:
#   0.52000045, 0.52000045, 0.52000049, 0.52000048, 0.52000048, 0.52000049 m
#   (each within 0.5 um of 0.52 m). Every leg is 9.80 deg (0.171 rad) from
#   the vertical, well inside base_joint_max_angle.

# Label used in messages and logs.
name: inria_left_hand_like

# Base joint centres A_i in the base frame [m], 6 rows of [x, y, z].
base_points:
  - [ 0.130979, -0.023095, 0.0]   # -10 deg
  - [ 0.130979,  0.023095, 0.0]   #  10 deg
  - [-0.045489,  0.124979, 0.0]   # 110 deg
  - [-0.085491,  0.101884, 0.0]   # 130 deg
  - [-0.085491, -0.101884, 0.0]   # 230 deg
  - [-0.045489, -0.124979, 0.0]   # 250 deg

# Platform joint centres b_i in the platform frame [m], 6 rows of [x, y, z].
# Must be planar (see planarity_tolerance).
platform_points:
  - [ 0.050780, -0.060518, 0.0]   # -50 deg
  - [ 0.050780,  0.060518, 0.0]   #  50 deg
  - [ 0.027020,  0.074236, 0.0]   #  70 deg
  - [-0.077800,  0.013718, 0.0]   # 170 deg
  - [-0.077800, -0.013718, 0.0]   # 190 deg
  - [ 0.027020, -0.074236, 0.0]   # 290 deg

# [min, max] of the geometric leg length |A_i B_i| = reading + offset [m],
# the same for every leg (a 6x2 list is also accepted): 15 cm stroke.
leg_length_range: [0.45, 0.60]

# Half-width of each leg-length reading's error [m] (+-5 um, as in Daney et
# al.), the same for every leg (a list of 6 is also accepted).
# Numbers are read as YAML 1.2 writes them: 5e-6 and 5.0e-6 are the same.
sensor_error: 5.0e-6

# Per-leg offset [m]: |A_i B_i| = reading_i + leg_offsets[i].
leg_offsets: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

# Largest distance [m] of a platform point to the least-squares plane of the
# platform points (the DK formulation needs a planar platform).
planarity_tolerance: 1.0e-9

# Major direction t_i of each base spherical joint, base frame (unit vectors
# after normalisation; here straight up).
base_joint_axes:
  - [0.0, 0.0, 1.0]
  - [0.0, 0.0, 1.0]
  - [0.0, 0.0, 1.0]
  - [0.0, 0.0, 1.0]
  - [0.0, 0.0, 1.0]
  - [0.0, 0.0, 1.0]

# Largest angle between a leg and its base joint axis [rad] (0.27 rad = 15.5 deg).
# The legs stay within 13.2 deg over the demo and benchmark trajectories
# (+-2 cm, +-3 deg around home); a wider cone admits a second assembly mode,
# rotated about 165 deg about z with its legs 17-23 deg from the vertical, so
# that relocalising by solve_all would never be unique.
base_joint_max_angle: 0.27
