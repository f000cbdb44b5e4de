# The lifted-sgbm network (configs/models/lifted-sgbm.yaml) with SGBM run on the input pair averaged 2x2
# (224x128 px, 32 disparities: an eighth of the pixel-disparities, so the near limit stays at 0.35 m):
# - sgbm_downsample: SGBM's points come from the half-size pair (simnav/perception/stereovoxelnet/
#   evidence_matcher.py); a quarter of the points, at half the disparity resolution. SGBM and the binning of its
#   points were about a third of the lifted-sgbm network's time (docs/results/lifted-network.md, "Speed").
# Weights of the lifted-sgbm preset load into it unchanged (the same layers); the evidence they see is sparser, so it
# is fine-tuned from them (simnav train --model lifted-sgbm-half --init simnav/weights/stereovoxelnet-lifted-sgbm.pt).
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
sgbm_downsample: 2
