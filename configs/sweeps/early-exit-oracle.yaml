# The early-exit policies' own cost in safety, measured where perception is right: ground-truth (oracle)
# occupancy with every tick perceived (always-full) against the `motion` policy's skipped ticks, on the 20 BARN
# worlds of the early-exit study, BARN protocol. The oracle costs no MACs, so compare the share of perceived
# ticks (`perceived ticks` in summary.md); with the network the MACs per simulated second follow that share
# (its sparse decoder costs nearly the same at every level). `motion` runs at the early-exit study's setting
# (0.1 m next to an obstacle, 0.1 rad, at least every 11th tick); early-exit-oracle-tight.yaml runs its defaults.
#   simnav sweep configs/sweeps/early-exit-oracle.yaml --workers 2
name: early-exit-oracle
configs: [../trials/barn.yaml]
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, trial.progress=false, perception.backend=oracle, early_exit.refresh_distance_near_m=0.1,
      early_exit.refresh_yaw_rad=0.1, early_exit.max_skip_ticks=10]
grid:
  early_exit.policy: [always-full, motion]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248]
seeds: [0]
