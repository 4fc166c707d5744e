# A workspace that holds a singularity of the default robot: turned about the
# vertical by 90 degrees, its legs line up. check-workspace answers SINGULAR
# with a witness: a pose q1 and a box q2 where det J^-1 has opposite signs.
workspace:
  x: [-0.01, 0.01]
  y: [-0.01, 0.01]
  z: [0.50, 0.52]
  roll: [-1, 1]
  pitch: [-1, 1]
  yaw: [80, 100]
angle_unit: deg
