# Training preset for the sim model on a simnav dataset (simnav train --model sim --config sim).
# Upstream's recipe (facts file section 10): Adam, lr 1e-3 constant, batch 4, the weighted soft-IoU loss over the
# four levels, the sparse decoder gated by the ground truth (teacher forcing).
#
# On the 2 project cores one step of batch 4 at 448x256 takes about 3 s alone and 10-20 s while other jobs share
# the cores (benchmarks/train.py), so an epoch of ~5000 samples is hours: validate on a fixed subset every 250
# steps and checkpoint every 100 steps, so a run can be stopped (SIGINT/SIGTERM) or killed at any time.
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
