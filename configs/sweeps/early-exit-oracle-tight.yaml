# The `motion` policy at a tighter setting than in the early-exit study, with ground-truth perception on the
# worlds of early-exit-oracle.yaml (compare with its rows): a new view after 0.05 m next to an obstacle (study:
# 0.1 m) or 0.05 rad of turn (study: 0.1 rad), and at least every 6th tick (study: every 11th). These are the
# policy's defaults (EarlyExitConfig); they are spelled out so this sweep keeps its meaning if those change.
#   simnav sweep configs/sweeps/early-exit-oracle-tight.yaml --workers 2
name: early-exit-oracle-tight
configs: [../trials/barn.yaml]
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, trial.progress=false, perception.backend=oracle, early_exit.refresh_distance_near_m=0.05,
      early_exit.refresh_yaw_rad=0.05, early_exit.max_skip_ticks=5]
grid:
  early_exit.policy: [motion]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248]
seeds: [0]
