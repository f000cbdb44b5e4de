# The lifted-sgbm-rows network (configs/models/lifted-sgbm-rows.yaml, stage R2) that also reads SGBM's free space:
# - sgbm_free_space: each 32^3 and 64^3 voxel gets the share of 3 x 3 sample pixels over its face where SGBM matched
#   a surface beyond the voxel (seen through) and in front of it (hidden), from the same disparity map
#   (simnav.perception.stereovoxelnet.free_space), through branches that start at zero. SGBM's points say where it
#   saw surfaces; a doorway's opening has none, like a wall SGBM could not match: this says where it saw through.
# Its weights start from stage R2, which it computes exactly until trained; stage R3, its shipped checkpoint
# simnav/weights/stereovoxelnet-lifted-sgbm-free.pt, is R2 grown so and fine-tuned 1,500 steps (simnav train --model
# lifted-sgbm-free --init simnav/weights/stereovoxelnet-lifted-sgbm-rows.pt ...; docs/results/lifted-network.md).
architecture: lifted
input_height_px: 256
input_width_px: 448
fx_px: 188.0
baseline_m: 0.12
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
half_context: true
lift_min_span_px: 1.0
level3_half_lift: true
sgbm_evidence: true
separable_features: true
sgbm_row_downsample: 4
sgbm_free_space: true
