# The early-exit study of early-exit-rows.yaml with stage N (lifted-sgbm-narrow, its shipped checkpoint
# simnav/weights/stereovoxelnet-lifted-sgbm-narrow.pt) on the project-machine-epyc-4 profile, which has a stage of
# its own for every shipped preset, timed round robin. The same 20 BARN worlds and 3 seeds, BARN protocol, every
# tick scored against the true depth; the policies, the motion policy's settings and the stuck rule as in
# early-exit-rows.yaml.
#   simnav sweep configs/sweeps/early-exit-narrow.yaml --workers 2      (180 trials; resumable)
name: early-exit-narrow
configs: [../trials/barn.yaml]
set: [trial.stuck_progress=euclidean, trial.progress=false, perception.backend=stereovoxelnet, perception.model=lifted-sgbm-narrow,
      trial.device=project-machine-epyc-4, trial.score_perception=true, early_exit.refresh_distance_m=0.3,
      early_exit.refresh_distance_near_m=0.05, early_exit.refresh_yaw_rad=0.05, early_exit.max_skip_ticks=5]
grid:
  early_exit.policy: [always-full, paper, motion]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248]
seeds: [0, 1, 2]
