# A fresh held-out set for the sim-trained networks, as a new user would make one: the settings of sim.yaml with
# another seed (so procedural worlds, textures, poses, light and sensor noise never seen in training) and no
# shipped mesh worlds (office and yard are training worlds of sim.yaml). Evaluate all of it:
#   simnav gen-data --config configs/data/sim.yaml --config configs/data/sim-fresh.yaml --out $DATA/sim-fresh
#   simnav eval --data $DATA/sim-fresh --split all --out results/eval-fresh
seed: 7
data:
  num_samples: 480
  samples_per_world: 24
  weight_mesh: 0.0
