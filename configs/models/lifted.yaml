# The lifted StereoVoxelNet (simnav's own design, simnav.perception.stereovoxelnet.lifted) for simnav's ZED2-like
# rig at the full render size: 448x256 px, fx = fy = 188 px, principal point at the image centre, baseline 0.12 m.
# Every voxel centre is projected into both feature maps with this camera, and the right map is sampled at the
# voxel's exact disparity f*b/z (five depth samples across the voxel): the geometry is computed, only the matching
# and the occupancy decision are learned. The fine 64^3 level samples the half-resolution maps (1/2 of 448 px),
# where a 0.2 m depth step at 3 m is 0.25 feature px (0.06 px at 1/4 of a 224 px input, the paper preset `sim`).
architecture: lifted
input_height_px: 256
input_width_px: 448
fx_px: 188.0
baseline_m: 0.12
# The default 64^3 ROI of 0.1 m (as configs/models/sim.yaml): x in [-3.2, 3.2), y in [-6.2, 0.2), z in [0, 6.4) m.
n_voxels: 64
voxel_size_m: 0.1
x_min_m: -3.2
y_min_m: -6.2
z_min_m: 0.0
lift_samples: 5
lift_groups: 8
decoder: sparse
threshold: 0.5
channels_last: true
