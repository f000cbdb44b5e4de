# The `sim` preset with the `subpixel` cost volume: Algorithm 1's depth slabs at quarter-column disparities
# (15 planes: 0, 0.5, 0.75, ..., 2.5, 3.25, 4, 5.75, 9.5, 28.25) instead of whole columns (8 planes: 0, 1, 2, 3, 4,
# 6, 9, 28), so the 1.3-6.4 m where most obstacles lie get 7 planes instead of 2 (simnav.perception.stereovoxelnet.
# disparities explains why; `simnav model-info --model sim-subpixel` lists them).
#   simnav train --data $DATA/sim --model sim-subpixel --config sim --out $RUNS/sim-subpixel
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
cost_volume: subpixel
decoder: sparse
threshold: 0.5
latent: 128
channels_last: true
