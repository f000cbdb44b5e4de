# The lifted-sgbm-separable network (configs/models/lifted-sgbm-separable.yaml) with SGBM's evidence from the pair
# whose rows are area-averaged 4x (448x64 px), the columns and the disparity range kept:
# - sgbm_row_downsample 4: a quarter of SGBM's pixel-disparities; the depth resolution, which only the columns carry,
#   stays that of the full pair (lifted-sgbm-half halves the columns too). SGBM was the largest stage of
#   lifted-sgbm-separable's call; on this image it takes 0.35-0.37x the time (benchmarks/sgbm_images.py,
#   docs/results/lifted-network.md, stage R).
# Its weights start from lifted-sgbm-separable's shipped checkpoint and are fine-tuned on the new evidence
# (simnav train --model lifted-sgbm-rows --init simnav/weights/stereovoxelnet-lifted-sgbm-separable.pt ...: stage
# R), then on the sim, BARN and doorway sets with the near range weighted (near_weight: stage R2, the shipped one and
# the default perception).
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
