# Closed loop with the lifted StereoVoxelNet (configs/models/lifted.yaml, its shipped checkpoint
# simnav/weights/stereovoxelnet-lifted.pt) on the worlds of barn-perception.yaml (20 BARN worlds and the three
# shipped ones), one seed, BARN protocol, device latency (configs/devices/project-machine.yaml), every level
# every tick (always-full), every tick scored against the true depth: its row compares with barn-perception's
# oracle and SGBM rows and with barn-network's paper network.
#   simnav sweep configs/sweeps/barn-lifted.yaml --workers 2
name: barn-lifted
configs: [../trials/barn.yaml]
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true,
      perception.backend=stereovoxelnet]
grid:
  perception.model: [lifted]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
