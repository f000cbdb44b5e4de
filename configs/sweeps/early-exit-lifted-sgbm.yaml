# The early-exit study with the lifted StereoVoxelNet that also takes SGBM's points (stage S, the default perception then, its
# shipped checkpoint simnav/weights/stereovoxelnet-lifted-sgbm.pt) on the 20 BARN worlds of early-exit-study.yaml
# x 3 seeds, BARN protocol, device latency (configs/devices/project-machine.yaml), every tick scored against the
# true depth:
#   always-full  every level every tick
#   paper        the paper's rule: one level finer when the near region holds an obstacle, one coarser when not
#   motion       the hysteresis levels, and a new perception tick only once the robot has driven 0.05 m (an
#                obstacle in the region) / 0.3 m (clear) or turned 0.05 rad since the last one, at least every
#                6th tick: the policy's defaults (EarlyExitConfig), the tight setting of early-exit-oracle-tight.yaml,
#                spelled out so this sweep keeps its meaning if those change
# Compare with early-exit-lifted.yaml (the lifted network without SGBM's points, the same trials otherwise).
#   simnav sweep configs/sweeps/early-exit-lifted-sgbm.yaml --workers 2
name: early-exit-lifted-sgbm
configs: [../trials/barn.yaml]
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, trial.progress=false, perception.backend=stereovoxelnet, perception.model=lifted-sgbm,
      trial.score_perception=true, early_exit.refresh_distance_m=0.3, early_exit.refresh_distance_near_m=0.05,
      early_exit.refresh_yaw_rad=0.05, early_exit.max_skip_ticks=5]
grid:
  early_exit.policy: [always-full, paper, motion]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248]
seeds: [0, 1, 2]
