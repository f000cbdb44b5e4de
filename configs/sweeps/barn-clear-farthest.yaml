# The default agent and network (stage R2, lifted-sgbm-rows) with the costmap clearing each bearing out to its
# farthest hit instead of its first (`costmap.clear_to=farthest`, simnav/mapping/costmap.py), on the worlds and
# settings of barn-free.yaml, whose lifted-sgbm-rows rows are the first-hit baseline: one seed, BARN protocol,
# every level every tick, every tick scored against the true depth, device latency on the round-robin profile
# (configs/devices/project-machine-epyc-2.yaml), the geodesic stuck rule.
#   simnav sweep configs/sweeps/barn-clear-farthest.yaml --workers 2
name: barn-clear-farthest
configs: [../trials/barn.yaml]
set: [trial.stuck_progress=geodesic, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.backend=stereovoxelnet, perception.model=lifted-sgbm-rows, trial.device=project-machine-epyc-2]
grid:
  costmap.clear_to: [farthest]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
