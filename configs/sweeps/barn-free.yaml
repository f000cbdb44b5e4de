# Stage R3 (lifted-sgbm-free: stage R2 with SGBM's free space, its shipped checkpoint
# simnav/weights/stereovoxelnet-lifted-sgbm-free.pt) beside stage R2 (lifted-sgbm-rows, the default) in closed loop,
# on the worlds of barn-perception.yaml: one seed, BARN protocol, every level every tick, every tick scored against
# the true depth. Device latency on the profile whose stages were timed round robin on the AMD EPYC host
# (configs/devices/project-machine-epyc-2.yaml: a stage for each shipped preset, R3's included); the stuck rule
# measures progress along the shortest path on the true map (the default).
#   simnav sweep configs/sweeps/barn-free.yaml --workers 2
name: barn-free
configs: [../trials/barn.yaml]
set: [trial.stuck_progress=geodesic, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.backend=stereovoxelnet, trial.device=project-machine-epyc-2]
grid:
  perception.model: [lifted-sgbm-rows, lifted-sgbm-free]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
