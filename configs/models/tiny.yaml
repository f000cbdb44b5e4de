# A tiny StereoVoxelNet for tests and smoke runs: 160x128 input (the smallest height the encoder takes), fx 67 px
# (configs/data/tiny.yaml's camera; generate its dataset with --set camera.height_px=128
# --set occupancy.n_voxels=64 --set occupancy.voxel_size_m=0.1), the sim preset's 64^3 ROI of 0.1 m.
input_height_px: 128
input_width_px: 160
fx_px: 67.0
baseline_m: 0.12
n_voxels: 64
voxel_size_m: 0.1
x_min_m: -3.2
y_min_m: -6.2
z_min_m: 0.0
alpha: 2
max_disparity_px: 192.0
drop_smallest: false
cost_volume: voxel
decoder: sparse
threshold: 0.5
latent: 128
channels_last: true
