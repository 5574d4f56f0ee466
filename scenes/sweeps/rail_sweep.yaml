# The sweeps' rail: raised spikes of 15, 10, 8 and 6 mm on ties 8 and 9 (x = 4.2 and 4.7 m),
# one of each rail's cameras. The speed presets start the cart so that recording (after a 1 s
# ramp to speed and 1 s at it) begins at x = 3.6 m at any speed, and cut the track to what each
# speed's recording needs: 1.4 m, and at least 2.4 s.
seed: 21
world:
  type: rail
  length_m: 5.6
  rail_section: 115RE
vehicle:
  speed_mps: 0.1
  start_x_m: 3.45
cameras:
  fps: 2
  distance_m: 0.6
  angle_deg: 30
defects:
  raised_spikes:
    - {tie: 8, rail: left, spike: gauge, height_mm: 15}
    - {tie: 8, rail: right, spike: gauge, height_mm: 10}
    - {tie: 9, rail: left, spike: gauge, height_mm: 8}
    - {tie: 9, rail: right, spike: gauge, height_mm: 6}
registration:
  method: ours
mapping:
  global: chain
inspection:
  method: ours
