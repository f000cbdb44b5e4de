# Closed loop with SGBM's evidence from the half-size pair (configs/models/lifted-sgbm-half.yaml, its shipped
# checkpoint simnav/weights/stereovoxelnet-lifted-sgbm-half.pt) on the worlds of barn-lifted-sgbm.yaml, as that
# sweep runs the default network: one seed, BARN protocol, device latency on the project-machine profile (the
# same layers as lifted-sgbm, so its lifted stage models it; SGBM's stage charges the eighth of the
# pixel-disparities it matches), every level every tick, every tick scored against the true depth.
#   simnav sweep configs/sweeps/barn-lifted-sgbm-half.yaml --workers 2
name: barn-lifted-sgbm-half
configs: [../trials/barn.yaml]
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.backend=stereovoxelnet]
grid:
  perception.model: [lifted-sgbm-half]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
