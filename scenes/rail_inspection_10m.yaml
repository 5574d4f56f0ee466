# Rail inspection: 10 m with one of each kind of defect the rig can see and some it cannot
# (raised spikes of 5-20 mm, missing spikes, a missing joint bolt, a stone on the railhead, an
# object in the gauge, weeds beside the rail and mid-gauge).
#   scanbench run scenes/rail_inspection_10m.yaml --out DIR
# `--set inspection.method=thesis` for the thesis's detector on the same runs.
seed: 9
world: {type: rail, length_m: 10}
vehicle: {speed_mps: 0.1}
cameras: {fps: 2}
mapping: {global: posegraph}
inspection: {method: ours}
defects:
  raised_spikes:
    - {tie: 3, rail: left, spike: gauge, height_mm: 10}
    - {tie: 6, rail: right, spike: gauge, height_mm: 15}
    - {tie: 9, rail: left, spike: gauge, height_mm: 8}
    - {tie: 12, rail: right, spike: gauge, height_mm: 5}
    - {tie: 15, rail: left, spike: gauge, height_mm: 20}
  missing_spikes:
    - {tie: 5, rail: left, spike: gauge}
    - {tie: 10, rail: right, spike: gauge}
  missing_bolts:
    - {joint: 0, rail: left, bolt: 0}
  railhead_objects:
    - {x_m: 7.5, rail: right, size_mm: 30}
  gauge_objects:
    - {x_m: 2.0, y_m: 0.0, size_mm: 60}
  vegetation:
    - {x_m: 4.3, y_m: 0.58, height_mm: 60}   # in the left camera's view, beside the rail
    - {x_m: 8.5, y_m: 0.2, height_mm: 80}    # mid-gauge: no camera sees it
