# The shipped `sim` preset with BatchNorm in the encoder (`encoder_norm: batch`), an experiment on why training
# stalls (docs/results/paper-network.md, "Where training stalls"):
#   simnav train --data $DATA/sim --model sim-bn --config sim --set lr=0.0003 --out $RUNS/sim-bn3
# Everything else is `sim.yaml` (its comments explain the values).
input_height_px: 128
input_width_px: 224
fx_px: 94.0
baseline_m: 0.12
n_voxels: 64
voxel_size_m: 0.1
x_min_m: -3.2
y_min_m: -6.2
z_min_m: 0.0
alpha: 2
max_disparity_px: 192.0
drop_smallest: false
cost_volume: voxel
decoder: sparse
threshold: 0.5
latent: 128
channels_last: true
encoder_norm: batch
