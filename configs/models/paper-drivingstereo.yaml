# StereoVoxelNet as published, for DrivingStereo (paper Table I and the public DrivingStereo loader; docs/references.md).
# Bottom-right 880x400 crop of the half-size DrivingStereo images, no resize, intrinsics of that camera.
input_height_px: 400
input_width_px: 880
fx_px: 1003.556
baseline_m: 0.54
# 64^3 voxels of 0.5 m: x in [-16, 16), y in [-31, 1) (31 m above to 1 m below the camera), z in [0, 32) m.
n_voxels: 64
voxel_size_m: 0.5
x_min_m: -16.0
y_min_m: -31.0
z_min_m: 0.0
# Depth step of 4 voxels (2 m) -> D_vox = [4, 5, 6, 7, 8, 9, 11, 13, 16, 21, 30] plus the 0 plane (12 planes).
alpha: 4
max_disparity_px: 192.0
drop_smallest: false
cost_volume: voxel
# The released checkpoint is the hierarchical dense model (Voxel2D_hie).
decoder: dense
threshold: 0.5
latent: 128
channels_last: true
