# Marking obstacles only within 3 m of the camera (costmap.obstacle_range_m, 5 m by default; clearing still reaches
# 5 m and stops at every bearing's first hit, near or far): stereo depth error grows with the square of the range
# (about 0.2 m at 4.5 m for a quarter-pixel disparity error on the default rig), so far hits widen obstacles into
# the gaps the planner needs. Stage N (lifted-sgbm-narrow) and the SGBM pipeline, with barn-narrow-default.yaml's
# worlds, seed, settings and profile; that sweep's rows are the 5 m baseline.
#   simnav sweep configs/sweeps/barn-obstacle-range.yaml --workers 2
name: barn-obstacle-range
configs: [../trials/barn.yaml]
set: [trial.stuck_progress=geodesic, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.model=lifted-sgbm-narrow, trial.device=project-machine-epyc-4, costmap.obstacle_range_m=3.0]
grid:
  perception.backend: [sgbm, stereovoxelnet]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
