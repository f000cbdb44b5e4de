# The lifted network with context (configs/models/lifted-context.yaml) whose 32^3 level also matches on the
# half-resolution maps:
# - level3_half_lift: the active 32^3 sites are lifted from the half-resolution maps too (twice the disparity
#   resolution of the quarter maps that the dense 32^3 lifting, and so the 8^3 and 16^3 levels, match on), and the
#   result is added to their quarter-resolution embedding through a linear layer that starts at zero.
# Weights of the lifted-context preset start it (simnav train --model lifted-fine --init LIFTED-CONTEXT.pt).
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
