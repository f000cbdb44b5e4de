# The paper's own-robot ground-truth grid (StereoVoxelNet, ZED2 on a Jackal): 64^3 voxels of 0.1 m,
# x in [-3.2, 3.2), y in [-6.3, 0.1), z in [0, 6.4) m in the left camera frame (y down).
occupancy:
  n_voxels: 64
  voxel_size_m: 0.1
  x_min_m: -3.2
  y_min_m: -6.3
  z_min_m: 0.0
