# A tiny dataset for tests and smoke runs: 96x160 images, 16^3 voxels of 0.4 m (the same 6.4 m ROI as the sim
# preset), 8 samples in 4 worlds. Sizes only; the randomisation is the default one.
camera:
  width_px: 160
  height_px: 96
  fx_px: 67.0
  fy_px: 67.0
occupancy:
  n_voxels: 16
  voxel_size_m: 0.4
  x_min_m: -3.2
  y_min_m: -6.2
  z_min_m: 0.0
world:
  texture_px: 64
data:
  num_samples: 8
  samples_per_world: 2
  png_compression: 1
