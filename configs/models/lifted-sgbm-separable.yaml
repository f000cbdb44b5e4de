# The lifted-sgbm network (configs/models/lifted-sgbm.yaml) with a lighter 2D feature extractor:
# - separable_features: the stem's second conv and the residual body's four 3x3 convs are depthwise-separable
#   (simnav/perception/stereovoxelnet/lifted.py, conv3x3_bn): 13k instead of 46k parameters, 0.23 instead of
#   0.78 GMAC for the pair; the features were the largest stage after SGBM (docs/results/lifted-network.md).
# Its weights start from a lifted-sgbm checkpoint: the features are distilled from it, the rest is copied
# (simnav distill-features --teacher simnav/weights/stereovoxelnet-lifted-sgbm.pt --model lifted-sgbm-separable
# ...), then the whole network is fine-tuned (simnav train --model lifted-sgbm-separable --init RUN/student.pt).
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
