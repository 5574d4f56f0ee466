# Road distresses: 10 m of ISO class B road with two potholes, a longitudinal, a transverse
# and an alligator crack, loose gravel and a patch, in the wheel paths the two cameras see.
seed: 21
world: {type: road, length_m: 10, iso_class: B}
vehicle: {speed_mps: 0.4}
cameras: {fps: 5}
sensor: {color: false}
defects:
  potholes:
    - {x_m: 3.0, y_m: 0.9, diameter_m: 0.45, depth_mm: 50}
    - {x_m: 6.5, y_m: -0.7, diameter_m: 0.25, depth_mm: 30}
  cracks:
    - {type: longitudinal, x_m: 2.0, y_m: -1.0, length_m: 2.0, width_mm: 6, depth_mm: 20}
    - {type: transverse, x_m: 5.0, y_m: 0.9, length_m: 1.0, width_mm: 12, depth_mm: 30}
    - {type: alligator, x_m: 8.0, y_m: -0.9, length_m: 1.0, width_mm: 3, depth_mm: 10}
  gravel:
    - {x_m: 4.5, y_m: -0.9, radius_m: 0.3, size_mm: [5, 20]}
  patches:
    - {x_m: 8.5, y_m: 0.9, length_m: 1.0, width_m: 0.8, height_mm: 4}
