# The lifted network of configs/models/lifted-fine.yaml (the shipped one) that also takes SGBM's disparity map:
# - sgbm_evidence: SGBM's points per voxel (count and face coverage, simnav/perception/stereovoxelnet/evidence.py)
#   are added to the dense 32^3 lifting and to each 64^3 site's embedding through branches that start at zero.
#   Beyond 2 m SGBM's 64^3 voxels beat the network's (docs/results/lifted-network.md, by depth band): SGBM refines
#   its disparity to 1/16 px at full resolution, where the learned matching resolves about a tenth of a feature px.
#   The network learns where to trust the points and where they are SGBM's phantoms.
# Weights of the lifted-fine preset start it as the same function
# (simnav train --model lifted-sgbm --init simnav/weights/stereovoxelnet-lifted.pt). Its shipped checkpoint,
# simnav/weights/stereovoxelnet-lifted-sgbm.pt, was the default perception until stage R2 (docs/results/lifted-network.md, stage S).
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
