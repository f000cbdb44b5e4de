# StereoVoxelNet for simnav's ZED2-like rig (simnav.config.CameraConfig defaults): 448x256 px, fx = fy = 188 px,
# baseline 0.12 m, camera 0.30 m above the ground, optical axis level, at the full render size.
#
# Input: the full 448x256 render, no resize (features 112x64, encoder flatten 256x2x4 = 2048, 3.7 M parameters,
# 4.70 G MACs: `simnav model-info --model sim-full`). Twice the depth resolution of the shipped `sim` preset
# (224x128) at about 3.4x its MACs. On the 2 project cores:
# - inference (benchmarks/network.py --model sim-full, channels_last, BN folded, sparse decoder): about 85 ms best
#   case per frame (features 60, cost volume 16, encoder 1.5, decoder 6 ms); the dense decoder adds about 25 ms;
# - training (benchmarks/train.py --model sim-full): about 0.65 samples/s at batch 4, so 10 epochs of the sim
#   dataset's 15,536 training samples take about 66 h: a preset for a GPU (see docs/results/paper-network.md).
input_height_px: 256
input_width_px: 448
fx_px: 188.0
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
# alpha 2 (0.2 m steps, as the paper's own-robot model): D_vox = [1, 2, 3, 4, 5, 6, 8, 11, 19] + 0 = 10 planes;
# the nearest plane (19 feature px = 76 px) is at z = 0.30 m. With fx 188 px the 1/4-resolution disparity is
# below 2 beyond 3 m, so a finer alpha would only add near planes (alpha 1: 14 planes) at 40% more cost volume.
alpha: 2
max_disparity_px: 192.0
drop_smallest: false
cost_volume: voxel
# Sparse decoding prunes the 16^3..64^3 levels to the children of occupied voxels (3-5x faster decoder).
decoder: sparse
threshold: 0.5
latent: 128
channels_last: true
