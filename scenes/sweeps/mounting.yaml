# Where to mount the cameras: distance from the rail 0.5-1.0 m x tilt 0-45 deg, at the
# thesis's 0.1 m/s and 2 FPS on the sweeps' rail.
#   scanbench sweep scenes/sweeps/mounting.yaml --out DIR
base: rail_sweep.yaml
axes:
  cameras.distance_m: [0.5, 0.6, 0.8, 1.0]
  cameras.angle_deg: [0, 15, 30, 45]
