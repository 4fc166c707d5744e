# 3-2-1 example robot of C. Grandon, D. Daney and Y. Papegay, "Combining CP
# and Interval Methods for solving the Direct Kinematic of a Parallel Robot
# under Uncertainties", Table 1 ("Numerical example", lengths there in mm,
# here in metres: mm / 1000).
#
# Architecture (their §2, eq. 1): legs 1, 2, 3 meet at the platform point B1,
# legs 4, 5 at B2, leg 6 at B3; the platform is known only through the
# interval distances |B1B2|, |B1B3|, |B2B3| (eq. 2). Base frame (their §3):
# A1 at the origin, A2 on the x axis, A3 in the xy plane, so
# x_A1 = y_A1 = z_A1 = y_A2 = z_A2 = z_A3 = 0 exactly.
#
# Every other base coordinate is known to 1 mm only: an interval [lo, hi],
# read outward (the decimal bounds are contained in the stored box).
#
# The leg lengths of Table 1 are measurements, not geometry (mm):
#   d11 = [1100, 1110], d21 = [900, 910], d31 = [1203, 1213],
#   d42 = [855, 865],   d52 = [801, 811], d63 = [872, 882].
# They are the readings 1.105, 0.905, 1.208, 0.860, 0.806, 0.877 m
# (gough_dk_ros.robot.GRANDON_321_READINGS, the midpoints) with the
# sensor_error of 0.005 m below.
#
# The paper's Table 2 gives, for one selected solution, half-widths of the
# enclosures of B1, B2, B3 (mm): 10.3, 9.57, 6.74, 23.5, 32.8, 7.22, 56.6,
# 23.1, 25.4 with its best algorithm (3B-consistency and bisection).
#
# Caution: as printed (the values below), the example has no solution: B3's
# three spheres never meet for any geometry in the boxes (proved by a complete
# certified search, test/test_uncertain.py). With delta_13 and delta_23
# swapped it has 8 real branches and reproduces Table 2 (the sampled hull of
# the selected branch is at 81-99 % of the published precision vector), so
# gough_dk_ros.robot.grandon_321() swaps them; grandon_321(as_printed=True)
# gives this file unchanged.

name: grandon_321

architecture: "3-2-1"

# Base joint centres A_i [m]; a coordinate is a number (exact) or [lo, hi].
base_points:
  - [0.0, 0.0, 0.0]                                    # A1
  - [[1.000, 1.001], 0.0, 0.0]                         # A2
  - [[0.799, 0.800], [1.199, 1.200], 0.0]              # A3
  - [[1.800, 1.801], [0.400, 0.401], [0.199, 0.200]]   # A4
  - [[2.099, 2.100], [0.900, 0.901], [0.099, 0.100]]   # A5
  - [[1.300, 1.301], [2.199, 2.200], [0.200, 0.201]]   # A6

# The platform, by the distances between its three joints [m] (Table 1:
# delta_12, delta_13, delta_23); the platform frame is the canonical
# triangle of their midpoints (b1 at the origin, b2 on x, b3 in the xy plane).
platform_distances:
  b1b2: [1.489, 1.490]
  b1b3: [1.256, 1.257]
  b2b3: [1.799, 1.800]

# [min, max] of every geometric leg length [m]; Table 1's legs lie in
# [0.801, 1.213] m.
leg_length_range: [0.5, 1.5]

# Half-width of each leg reading [m]: Table 1's 10 mm wide intervals.
sensor_error: 0.005

leg_offsets: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
