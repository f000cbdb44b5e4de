# The early-exit study of early-exit-lifted-sgbm.yaml with stage R2 (lifted-sgbm-rows, its shipped checkpoint
# simnav/weights/stereovoxelnet-lifted-sgbm-rows.pt), the default perception, on the project-machine-epyc
# profile, which has a stage of its own for each shipped preset (on the project-machine profile its separable convs
# would be charged at the dense layers' rate). The same 20 BARN worlds and 3 seeds,
# BARN protocol, every tick scored against the true depth; the policies and the motion policy's settings as in
# early-exit-lifted-sgbm.yaml.
#   simnav sweep configs/sweeps/early-exit-rows.yaml --workers 2      (180 trials; resumable)
name: early-exit-rows
configs: [../trials/barn.yaml]
# trial.stuck_progress pins what its committed tables ran with (progress as the straight-line distance).
set: [trial.stuck_progress=euclidean, trial.progress=false, perception.backend=stereovoxelnet, perception.model=lifted-sgbm-rows,
      trial.device=project-machine-epyc, trial.score_perception=true, early_exit.refresh_distance_m=0.3,
      early_exit.refresh_distance_near_m=0.05, early_exit.refresh_yaw_rad=0.05, early_exit.max_skip_ticks=5]
grid:
  early_exit.policy: [always-full, paper, motion]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248]
seeds: [0, 1, 2]
