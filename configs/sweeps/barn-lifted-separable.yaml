# The default network against stage P (the same with depthwise-separable feature convs, preset
# lifted-sgbm-separable, its shipped checkpoint simnav/weights/stereovoxelnet-lifted-sgbm-separable.pt) in closed
# loop, on the worlds of barn-lifted-sgbm.yaml: one seed, BARN protocol, every level every tick, every tick scored
# against the true depth. Device latency on the profile calibrated on the AMD EPYC host with today's implementation
# (configs/devices/project-machine-epyc.yaml), which has a stage of its own for each shipped preset: the separable
# convs cost more per MAC than dense ones, so the project-machine profile's per-GMAC rate would understate them.
#   simnav sweep configs/sweeps/barn-lifted-separable.yaml --workers 2
name: barn-lifted-separable
configs: [../trials/barn.yaml]
# trial.stuck_progress pins what its committed tables ran with (progress as the straight-line distance).
set: [trial.stuck_progress=euclidean, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.backend=stereovoxelnet, trial.device=project-machine-epyc]
grid:
  perception.model: [lifted-sgbm, lifted-sgbm-separable]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
