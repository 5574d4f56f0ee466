# The thesis's road run (ch. 6): 100 m of coarse concrete, 0.4 m/s, 5 FPS (8 cm between
# frames), two cameras looking straight down from a trailer (0.75 m above the road, one over
# each wheel path), towed at constant throttle. `scanbench simulate scenes/road_100m.yaml --out
# DIR` records it; `scanbench scene scenes/road_100m.yaml --export road.ply --truth truth/`
# exports the world alone.
seed: 61
world:
  type: road
  length_m: 100
  iso_class: B
  lane_width_m: 3.5
  macrotexture_mm: 0.8
vehicle:
  speed_mps: 0.4
cameras:
  fps: 5
defects:
  potholes:
    - {x_m: 23.0, y_m: 0.9, diameter_m: 0.45, depth_mm: 50}
    - {x_m: 61.5, y_m: -0.4, diameter_m: 0.8, depth_mm: 80}
    - {x_m: 88.0, y_m: -0.9, diameter_m: 0.25, depth_mm: 30}
  cracks:
    - {type: longitudinal, x_m: 10.0, y_m: 0.3, length_m: 6.0, width_mm: 6, depth_mm: 20}
    - {type: transverse, x_m: 40.0, y_m: 0.0, length_m: 3.2, width_mm: 12, depth_mm: 30}
    - {type: alligator, x_m: 72.0, y_m: 0.9, length_m: 1.2, width_mm: 3, depth_mm: 10}
  gravel:
    - {x_m: 50.0, y_m: -0.9, radius_m: 0.4, size_mm: [5, 20]}
  patches:
    - {x_m: 30.0, y_m: -0.9, length_m: 1.5, width_m: 1.0, height_mm: 4}
