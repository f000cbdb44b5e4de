# How fast the costmap forgets an obstacle the network saw once, with the shipped network on the worlds of
# barn-network.yaml. A hit adds costmap.hit_log_odds (0.85), a frame that sees the cell free adds miss_log_odds;
# the cell is an obstacle from 0.5. At the default -0.4 one clear frame erases an obstacle seen once; the network
# misses more than it imagines (near_recall well below 1, few phantoms; `simnav render --perception
# stereovoxelnet`), so an obstacle it found and then lost for a frame is cleared exactly when the robot closes
# in. -0.15 keeps it for two clear frames, -0.05 for seven. Each tick is scored against the truth.
#   simnav sweep configs/sweeps/barn-network-clearing.yaml --workers 2
name: barn-network-clearing
configs: [../trials/barn.yaml]
# The paper network (perception.model=sim), as in the tables of this sweep in docs/results/.
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, perception.model=sim, trial.progress=false, early_exit.policy=always-full, perception.backend=stereovoxelnet,
      trial.score_perception=true]
grid:
  costmap.miss_log_odds: [-0.4, -0.15, -0.05]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
