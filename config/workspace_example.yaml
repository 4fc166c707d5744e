# A workspace for `gough-dk check-workspace` (Merlet §5.1.4, Table 2's first
# workspace): the platform centre within x, y ± 5 cm, z in [45, 50] cm, and
# each angle within ±5 degrees (roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)).
workspace:
  x: [-0.05, 0.05]        # m
  y: [-0.05, 0.05]        # m
  z: [0.45, 0.50]         # m
  roll: [-5, 5]
  pitch: [-5, 5]
  yaw: [-5, 5]
angle_unit: deg           # rad (default) or deg
tolerance: 0.0005         # ± on every base and platform coordinate [m]; omit to keep the robot file's
geometry: auto            # intervals (D), variables (V), or auto: D, then V if D leaves boxes unresolved
budget_s: 600             # deadline for the whole check [s]
