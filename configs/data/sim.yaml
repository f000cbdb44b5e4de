# The training set of the shipped `sim` StereoVoxelNet (configs/models/sim.yaml): the default ZED2-like rig
# (448x256 px, fx = fy = 188 px, baseline 0.12 m, 0.30 m above the ground) and the default 64^3 ROI of 0.1 m
# (x in [-3.2, 3.2), y in [-6.2, 0.2), z in [0, 6.4) m, left camera optical frame).
#
# Worlds: procedural cluttered / corridor / office worlds with fresh seeds, plus the shipped office and yard
# (train) and warehouse (held out: test). Procedural worlds are split by a hash of their name: about 10% val,
# 10% test. The warehouse then makes 1584 of the 3024 test frames: score the kinds of world apart with
# `python benchmarks/eval_by_world.py --data $DATA/sim`. Per world: texture strength (or the world's own) and new
# texture patterns; per sample: pose (80% with an obstacle 0.3-3 m from the footprint, half of them heading at
# it), light, sensor model within ZED2-like ranges, camera height +-2 cm and pitch +-0.86 degrees.
#
# Size: benchmarks/datagen.py measured 5.2 samples/s with 2 workers (3.2 with 1) on the project's 2 cores while
# other jobs kept the load at 5, so 20000 samples take about 1.1 h (about 0.6 h on an idle machine), ~9 GB. Run:
#   simnav gen-data --config configs/data/sim.yaml --out $DATA/sim --workers 2
seed: 0
data:
  num_samples: 20000
  samples_per_world: 24
