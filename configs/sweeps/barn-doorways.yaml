# Stage R2, the default perception: stage R fine-tuned on doorway frames (preset lifted-sgbm-rows, its checkpoint
# simnav/weights/stereovoxelnet-lifted-sgbm-rows.pt) beside the oracle and the SGBM pipeline, on the worlds of
# barn-perception.yaml: one seed, BARN protocol, every level every tick, every tick scored against the true depth.
# Device latency on the profile calibrated on the AMD EPYC host (configs/devices/project-machine-epyc.yaml).
#   simnav sweep configs/sweeps/barn-doorways.yaml --workers 2
name: barn-doorways
configs: [../trials/barn.yaml]
# trial.stuck_progress pins what its committed tables ran with (progress as the straight-line distance).
set: [trial.stuck_progress=euclidean, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.model=lifted-sgbm-rows, trial.device=project-machine-epyc]
grid:
  perception.backend: [oracle, sgbm, stereovoxelnet]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
