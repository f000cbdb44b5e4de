# The shipped network in closed loop on the worlds of barn-network.yaml with two costmap choices crossed: which
# octree level feeds the costmap (3 = 32^3 voxels of 0.2 m, 4 = 64^3 of 0.1 m; the `fixed` early-exit policy
# decodes up to it every tick) and from which occupancy probability a voxel counts as an obstacle (0.5, 0.3).
# The network's misses are what end most of its trials (collisions, barn-network rows); a coarser level or a
# lower threshold trades phantom obstacles for fewer misses. The level-4 / 0.5 cell is barn-network.yaml again.
#   simnav sweep configs/sweeps/barn-network-costmap.yaml --workers 2
name: barn-network-costmap
configs: [../trials/barn.yaml]
# The paper network (perception.model=sim), as in the tables of this sweep in docs/results/.
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, perception.model=sim, trial.progress=false, early_exit.policy=fixed, perception.backend=stereovoxelnet]
grid:
  early_exit.fixed_level: [3, 4]
  costmap.occupancy_threshold: [0.5, 0.3]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
