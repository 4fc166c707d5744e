# A workspace for `gough-dk calibration-plan` (and `gough-dk check-workspace`): where the
# default robot can be measured for its calibration. The platform centre within x, y ± 2 cm,
# z in [50, 53] cm, each angle within ±5 degrees (R = Rz(yaw) Ry(pitch) Rx(roll)); it is proved
# reachable and singularity-free for the default robot in about 40 s.
workspace:
  x: [-0.02, 0.02]        # m
  y: [-0.02, 0.02]        # m
  z: [0.50, 0.53]         # m
  roll: [-5, 5]
  pitch: [-5, 5]
  yaw: [-5, 5]
angle_unit: deg           # rad (default) or deg
