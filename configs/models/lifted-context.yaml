# The lifted network (configs/models/lifted.yaml) with context for its matching:
# - half_context: the quarter-resolution features, through a 1x1 conv and bilinear 2x upsampling, are added to the
#   half-resolution maps that the 64^3 level matches on (zero at the start: weights of the lifted preset start it as
#   the same function);
# - lift_min_span_px: a voxel's five depth samples cover at least 1 feature px of disparity around its own, so a
#   mid-range or far voxel (its own span is 0.03-0.3 px) sees on which side of it the correlation peaks.
# Weights of the lifted preset start it (simnav train --model lifted-context --init LIFTED.pt).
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
