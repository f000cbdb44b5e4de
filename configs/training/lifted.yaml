# Training preset for the lifted network (simnav train --model lifted --config lifted), end to end from fresh
# weights: the matching features learn from the occupancy loss through the lifting, whose geometry is fixed.
#
# The loss is what the robot needs: soft IoU per sample (a frame with few obstacles counts as much as a wall),
# and the voxel rows in the costmap's height band weigh twice the rest. The sparse levels are gated by the ground
# truth or the model's own prediction (union), so they also learn to empty the children of false positives.
# The features also learn to match at every pixel: a softmax over the quarter-resolution matching volume (integer
# disparities 0..23) is fitted to the dataset's dense disparity maps (the plane loss). The occupancy loss alone
# reaches the features only through the voxels the octree opens.
plane_loss_weight: 0.5
iou_reduction: sample
band_weight: 2.0
train_masks: union
decoder: sparse
val_decoder: sparse
batch_size: 4
epochs: 4
lr: 0.001
schedule: cosine
warmup_steps: 100
grad_clip_norm: 5.0
val_every_steps: 500
val_subset: 64
val_max_samples: 240
val_batch_size: 4
checkpoint_every_steps: 100
plot_every_steps: 250
log_every_steps: 10
threads: 2
num_workers: 1
deterministic: true
