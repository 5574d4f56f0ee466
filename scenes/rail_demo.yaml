# A 10 m rail demo: survey run (no defects) builds the prior map, the inspection run has
# raised spikes injected and is compared with it. Keys: shared/DESIGN.md and README.md.
seed: 7
world:
  type: rail
  length_m: 10
  rail_section: 115RE
  gauge_mm: 1435
  tie_spacing_in: 19.5
vehicle:
  speed_mps: 0.1
cameras:
  fps: 2
  distance_m: 0.6
  angle_deg: 30
defects:
  raised_spikes:
    - {tie: 4, rail: left, spike: 0, height_mm: 20}
    - {tie: 7, rail: right, spike: 1, height_mm: 12}
    - {tie: 11, rail: left, spike: 1, height_mm: 15}
  railhead_objects:
    - {x_m: 5.0, rail: left, size_mm: 40}     # a ballast stone on the railhead
  random:
    count: 2
    seed: 3
    types: [raised_spike]
    height_mm: [10, 30]
registration:
  method: ours
mapping:
  global: posegraph     # chain: the pairs chained; posegraph: skip edges + Ceres
inspection:
  method: thesis
