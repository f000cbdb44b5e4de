# The costmap threshold 0.3 of barn-lifted-costmap.yaml on the early-exit study's 20 BARN worlds x 3 seeds, every
# level every tick: its row compares with the always-full row of early-exit-lifted.yaml (threshold 0.5, the same
# trials otherwise), with three times the trials of the one-seed sweep.
#   simnav sweep configs/sweeps/barn-lifted-costmap-seeds.yaml --workers 2
name: barn-lifted-costmap-seeds
configs: [../trials/barn.yaml]
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.backend=stereovoxelnet, perception.model=lifted]
grid:
  costmap.occupancy_threshold: [0.3]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248]
seeds: [0, 1, 2]
