# The thesis's road roughness study (sec. 6.2, fig. 6.7): 30 m of concrete without distress,
# 0.4 m/s, 5 FPS, the trailer's two down-looking cameras. `scanbench experiment road-roughness`
# runs it once per ISO 8608 class (world.iso_class) and compares the measured reference plane,
# wheel-path profiles and IRI with the true road's.
seed: 61
world:
  type: road
  length_m: 30
  lane_width_m: 3.5
  macrotexture_mm: 0.8
vehicle:
  speed_mps: 0.4
cameras:
  fps: 5
