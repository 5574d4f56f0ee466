# mounting.yaml with the map's edge normals (mapping.edge_normal_radius_px: 1): where the 7 x 7
# normal windows straddle an edge, 3 x 3 windows give the map its normals, so that a spike's
# head keeps its points from farther away.
#   scanbench sweep scenes/sweeps/mounting_edge_normals.yaml --out DIR
base: rail_sweep.yaml
set: {mapping.edge_normal_radius_px: 1}
axes:
  cameras.distance_m: [0.5, 0.6, 0.8, 1.0]
  cameras.angle_deg: [0, 15, 30, 45]
