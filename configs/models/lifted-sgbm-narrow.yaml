# The default network (lifted-sgbm-rows, stage R2) with a quarter-resolution matching map of 16 channels instead
# of 32: the dense 32^3 lifting samples and correlates half as many channels at every voxel in view, and the
# residual body before it is half as wide. Its weights start from stage R2's shipped checkpoint, the quarter-map
# layers cut to their first channels (simnav/training/narrowing.py), and are fine-tuned
# (docs/results/lifted-network.md, "A narrower quarter map").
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
quarter_channels: 16
