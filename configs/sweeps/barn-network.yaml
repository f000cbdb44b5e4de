# Closed loop with the shipped StereoVoxelNet checkpoint on the worlds of barn-perception.yaml (20 BARN worlds and
# the three shipped ones), one seed, BARN protocol, device latency (configs/devices/project-machine.yaml), every
# level every tick (always-full), so its rows compare with that sweep's oracle and SGBM rows; every tick scored
# against the true depth.
#   simnav sweep configs/sweeps/barn-network.yaml --workers 2
name: barn-network
configs: [../trials/barn.yaml]
# The paper network (perception.model=sim), as in the tables of this sweep in docs/results/.
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, perception.model=sim, trial.progress=false, early_exit.policy=always-full, trial.score_perception=true]
grid:
  perception.backend: [stereovoxelnet]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
