# StereoVoxelNet for simnav's ZED2-like rig (simnav.config.CameraConfig defaults: 448x256 px, fx = fy = 188 px,
# baseline 0.12 m, camera 0.30 m above the ground, optical axis level), fed the render area-averaged to half size:
# 224x128 px, fx 94 px (features 56x32, encoder flatten 256x1x2 = 512). The shipped checkpoint uses this preset.
#
# Why half size: on the 2 project cores training is the bottleneck. `python benchmarks/train.py --model sim` and
# `--model sim-full` measure about 3.4-3.7 samples/s here against 0.65 at the full 448x256 (sim-full), so a few
# hours of CPU training see several epochs instead of a fraction of one; inference is about 4x cheaper too.
# The price is depth resolution: the 1/4-resolution disparity of a point 2.8 m away is 1 px (5.6 m at full size).
input_height_px: 128
input_width_px: 224
fx_px: 94.0
baseline_m: 0.12
# 64^3 voxels of 0.1 m (the paper's own-robot resolution): x in [-3.2, 3.2), z in [0, 6.4) m ahead.
# y in [-6.2, 0.2): the ground lies at y = +0.30 m, so the lowest voxel row spans 0.10-0.20 m above the ground:
# obstacles of 10 cm and taller are in the grid, the floor (and its depth noise, about 1-2 cm) is not.
# Everything up to 6.5 m above the camera is covered, far above anything a ground robot can hit.
n_voxels: 64
voxel_size_m: 0.1
x_min_m: -3.2
y_min_m: -6.2
z_min_m: 0.0
# alpha 2 (0.2 m steps, as the paper's own-robot model): D_vox = [1, 2, 3, 4, 6, 9, 28] + 0 = 8 planes
# (`simnav model-info --model sim`); at 1/4 of the 224 px input the disparity plane 1 lies at z = 2.82 m, plane 2
# at 1.41 m, so depth beyond about 3 m is left to the features (sub-pixel matching cost), not to the planes.
alpha: 2
max_disparity_px: 192.0
drop_smallest: false
cost_volume: voxel
# Sparse decoding prunes the 16^3..64^3 levels to the children of occupied voxels (3-5x faster decoder).
decoder: sparse
threshold: 0.5
latent: 128
channels_last: true
