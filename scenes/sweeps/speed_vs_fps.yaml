# How fast can the cart go, at what frame rate? Speed 0.05-2 m/s x frame rate 2-30 FPS on the
# sweeps' rail (raised spikes of 15, 10, 8 and 6 mm). Each speed starts the cart where its
# recording begins at x = 3.6 m and has the track its recording needs (1.4 m, at least 2.4 s).
#   scanbench sweep scenes/sweeps/speed_vs_fps.yaml --out DIR      (about 50 min on 2 cores)
#   /usr/bin/python3 scripts/plot_sweep.py DIR/results.csv
# speed_vs_fps_coarse.yaml leaves out 0.05 m/s, half of this grid's frames.
base: rail_sweep.yaml
axes:
  vehicle.speed_mps, vehicle.start_x_m, world.length_m:
    - [0.05, 3.525, 5.6]
    - [0.1, 3.45, 5.6]
    - [0.25, 3.225, 5.6]
    - [0.5, 2.85, 5.6]
    - [1.0, 2.1, 6.6]
    - [2.0, 0.6, 9.0]
  cameras.fps: [2, 5, 10, 30]
