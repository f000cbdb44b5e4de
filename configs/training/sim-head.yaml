# Second stage for the sim model (simnav train --model sim --config sim-head --init CKPT): keep the front end
# (feature extractor, channel reduction, cost volume) of a run trained with configs/training/sim.yaml and train the
# encoder and the octree decoder alone, on cost volumes computed once per sample (simnav.training.volume_cache).
#
# Why: on the 2 project cores a whole step of the sim preset sees about 4 samples/s, so a few hours are about one
# epoch, and the encoder is what learns slowly (benchmarks/encoder_capacity.py: even on perfect cost volumes it
# needs hundreds of passes over the same samples). Without the front end a step sees 17x the samples per second
# (`python benchmarks/train.py --data $DATA/sim --batch-sizes 4 16 --front-ends trained frozen`, fresh
# weights) to 27x (this preset's run against the whole-network run it started from, median of their logs), so an
# hour is about a dozen epochs. Building the cache takes one front-end pass over the train and val splits (about
# 19 min for the sim dataset, resumable) and about 66 KB of disk per sample (1 GB for its train split).
#
# Settings: batch 16 (steps are cheap; four times upstream's batch for steadier gradients), Adam at 3e-4 (1e-3 is
# too high for the encoder at batch 4 in benchmarks/encoder_capacity.py) falling on a cosine to 5% at the end,
# no plane loss (it would train the frozen front end), the sim preset's union gating of the sparse decoder.
freeze_front_end: true
plane_loss_weight: 0.0
train_masks: union
batch_size: 16
epochs: 12
lr: 0.0003
schedule: cosine
decoder: sparse
val_decoder: sparse
val_every_steps: 1000
val_subset: 192
val_max_samples: 480
val_batch_size: 16
checkpoint_every_steps: 500
plot_every_steps: 500
log_every_steps: 10
threads: 2
num_workers: 1
deterministic: true
