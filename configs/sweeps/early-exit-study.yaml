# The early-exit study: StereoVoxelNet (the shipped checkpoint) with three early-exit policies on the 20 BARN
# worlds of barn-perception.yaml x 3 seeds, BARN protocol, device latency (configs/devices/project-machine.yaml):
#   always-full  every level every tick (what the paper's own robot node did)
#   paper        the paper's rule: one level finer when the near region holds an obstacle, one coarser when not
#   motion       the hysteresis levels, and a new perception tick only once the robot has driven 0.1 m (an
#                obstacle in the region) / 0.3 m (clear) or turned 0.1 rad since the last one, at least every
#                11th tick (simnav.perception.early_exit.MotionPolicy; looser than its defaults, which came after
#                this study from early-exit-oracle*.yaml)
# The `hysteresis` policy can be added to the grid; it skips ticks only once its region has stayed clear, and
# skip_ticks_when_clear below applies to it alone, the refresh_* and max_skip_ticks settings to `motion` alone.
#   simnav sweep configs/sweeps/early-exit-study.yaml --workers 2
name: early-exit-study
configs: [../trials/barn.yaml]
# The paper network (perception.model=sim), as in the tables of this sweep in docs/results/.
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, perception.model=sim, trial.progress=false, perception.backend=stereovoxelnet, early_exit.skip_ticks_when_clear=2,
      early_exit.refresh_distance_near_m=0.1, early_exit.refresh_yaw_rad=0.1, early_exit.max_skip_ticks=10]
grid:
  early_exit.policy: [always-full, paper, motion]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248]
seeds: [0, 1, 2]
