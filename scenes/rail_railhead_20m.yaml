# The thesis's map-reliability study (sec. 5.1.2): 20 m of railhead mapped over repeated runs
# (change `seed` per run); no defects.
seed: 20
world:
  type: rail
  length_m: 20
  rail_section: 115RE
vehicle:
  speed_mps: 0.1
cameras:
  fps: 2
