# Stage N (lifted-sgbm-narrow: stage R2 with a 16-channel quarter map, its shipped checkpoint
# simnav/weights/stereovoxelnet-lifted-sgbm-narrow.pt) beside stage R2 (lifted-sgbm-rows, the default) in closed
# loop, on the worlds of barn-perception.yaml: one seed, BARN protocol, every level every tick, every tick scored
# against the true depth, the geodesic stuck rule. Device latency on a profile whose stages for both were timed
# round robin on the AMD EPYC host (configs/devices/project-machine-epyc-3.yaml).
#   simnav sweep configs/sweeps/barn-narrow-seed1.yaml --workers 2  (barn-narrow.yaml on seed 1)
name: barn-narrow-seed1
configs: [../trials/barn.yaml]
set: [trial.stuck_progress=geodesic, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.backend=stereovoxelnet, trial.device=project-machine-epyc-3]
grid:
  perception.model: [lifted-sgbm-rows, lifted-sgbm-narrow]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [1]
