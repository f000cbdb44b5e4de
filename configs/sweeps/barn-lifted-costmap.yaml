# The lifted network (the shipped checkpoint) in closed loop on the worlds of barn-lifted.yaml with a lower
# occupancy threshold for the costmap: from which probability a voxel counts as an obstacle. The export folds its
# decision threshold (0.07) into the heads, so 0.5 (barn-lifted.yaml, the default) is the network's own decision;
# 0.4 and 0.3 correspond to raw probabilities of about 0.048 and 0.031. The sparse decoder still opens the next
# level at 0.5, so a lower costmap threshold adds only voxels the network computed and doubted. Its misses within
# 2 m (near recall 0.72) end some trials in collisions; a lower threshold trades them for phantom obstacles.
#   simnav sweep configs/sweeps/barn-lifted-costmap.yaml --workers 2
name: barn-lifted-costmap
configs: [../trials/barn.yaml]
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.backend=stereovoxelnet, perception.model=lifted]
grid:
  costmap.occupancy_threshold: [0.4, 0.3]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
