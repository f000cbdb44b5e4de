# Training preset for the sim model on a simnav dataset (simnav train --model sim --config sim).
# Upstream's recipe (the public training script, docs/references.md [SVN code]): Adam, lr 1e-3 constant, batch 4, the weighted soft-IoU loss over the
# four levels, the sparse decoder gated by the ground truth (teacher forcing).
#
# On the 2 project cores one step of batch 4 at the sim preset's 224x128 input takes about 1.2 s alone
# (benchmarks/train.py), so an epoch of the 15,536 training samples is over an hour: validate on a fixed subset
# every 250 steps and checkpoint every 100 steps, so a run can be stopped (SIGINT/SIGTERM) or killed at any time.
#
# One addition to upstream's recipe: an auxiliary loss on the cost volume (plane_loss_weight), a softmax over its
# disparity planes against the dataset's disparity maps. With the occupancy loss alone the features learn only
# through the encoder's global latent, and the sim model's 8^3 prediction stayed the same for every input (the
# prior: "the lowest row is occupied", soft IoU 0.15) through the first 600 steps of two runs.
plane_loss_weight: 0.3
# And a second one: the sparse decoder is gated by the ground truth OR its own prediction while training, so the
# finer levels also learn to empty the children of voxels it wrongly calls occupied, which is what they meet when
# deployed; ground-truth gating alone left the deployed (own-mask) validation loss at 0.86 against 0.54 in training.
train_masks: union
batch_size: 4
epochs: 30
lr: 0.001
schedule: constant
decoder: sparse
val_decoder: sparse
val_every_steps: 250
val_subset: 48
val_max_samples: 192
val_batch_size: 4
checkpoint_every_steps: 100
plot_every_steps: 50
threads: 2
num_workers: 1
deterministic: true
