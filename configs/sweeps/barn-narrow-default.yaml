# Stage N (lifted-sgbm-narrow, its shipped checkpoint simnav/weights/stereovoxelnet-lifted-sgbm-narrow.pt) beside
# the oracle and the SGBM pipeline, on the worlds of barn-perception.yaml: one seed, BARN protocol, every level
# every tick, every tick scored against the true depth, the geodesic stuck rule. Device latency on the profile
# whose stages for every shipped preset were timed round robin on the AMD EPYC host
# (configs/devices/project-machine-epyc-4.yaml).
#   simnav sweep configs/sweeps/barn-narrow-default.yaml --workers 2
name: barn-narrow-default
configs: [../trials/barn.yaml]
set: [trial.stuck_progress=geodesic, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.model=lifted-sgbm-narrow, trial.device=project-machine-epyc-4]
grid:
  perception.backend: [oracle, sgbm, stereovoxelnet]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
