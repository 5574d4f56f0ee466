# A curved track: 2 m of tangent, a 6 m clothoid spiral into an 80 m left-hand curve with 50 mm
# of superelevation, 8 m of circular body, a 6 m spiral out and 2 m of tangent, on a 1 % grade.
# Survey and inspection runs as in rail_demo; raised spikes injected at random.
seed: 24
world:
  type: rail
  length_m: 24
  rail_section: 115RE
  grade_percent: 1.0
  curves:
    - {start_m: 2, spiral_m: 6, length_m: 8, radius_m: 80, superelevation_mm: 50}
vehicle:
  speed_mps: 0.1
cameras:
  fps: 2
defects:
  random:
    count: 6
    seed: 2
    types: [raised_spike]
    height_mm: [10, 30]
