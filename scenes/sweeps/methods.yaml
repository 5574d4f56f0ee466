# The registration methods side by side, chained and through the pose graph, on the sweeps'
# rail at 0.1 m/s and 2 FPS.
#   scanbench sweep scenes/sweeps/methods.yaml --out DIR
base: rail_sweep.yaml
axes:
  registration.method: [ours, pcl_icp, pcl_gicp, pcl_ndt, thesis]
  mapping.global: [chain, posegraph]
