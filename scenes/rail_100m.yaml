# The thesis's long rail run (sec. 5.1): 100 m of track, 0.1 m/s, 2 FPS, two Kinect v2.
seed: 100
world:
  type: rail
  length_m: 100
  rail_section: 115RE
vehicle:
  speed_mps: 0.1
cameras:
  fps: 2
defects:
  random:
    count: 20
    types: [raised_spike]
    height_mm: [10, 30]
