# barn-network.yaml with a lower occupancy threshold in the costmap: a voxel of the finest decoded level counts as
# an obstacle from this probability on (default 0.5). The network's misses are what end its trials in collisions
# (the barn-network rows), so this asks whether trading phantom obstacles for fewer misses pays in closed loop.
#   simnav sweep configs/sweeps/barn-network-threshold.yaml --workers 2
name: barn-network-threshold
configs: [../trials/barn.yaml]
set: [trial.progress=false, early_exit.policy=always-full, perception.backend=stereovoxelnet]
grid:
  costmap.occupancy_threshold: [0.3, 0.2]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
