# Frames before doorways, for fine-tuning the networks on the free gaps they closed (benchmarks/doorways.py):
# the settings of sim.yaml with another seed, procedural offices and the shipped office only, and 70% of the poses
# 0.4-2.5 m before a 0.6-1.5 m doorway, aimed at the opening (the rest drawn as in sim.yaml). Procedural offices
# split by a hash of their name as in sim.yaml (the office is a training world), so its test split holds
# unseen doorways. Train on it beside the sim and BARN sets:
#   simnav gen-data --config configs/data/sim.yaml --config configs/data/doorways.yaml --out $DATA/doorways --workers 2
seed: 11
data:
  num_samples: 6000
  samples_per_world: 24
  weight_cluttered: 0.0
  weight_corridor: 0.0
  weight_office: 0.85
  weight_mesh: 0.15
  mesh_worlds: [office]
  doorway_prob: 0.7
