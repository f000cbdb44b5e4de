# Closed loop on 20 BARN worlds (every ~13th index: density rises with the index) and the three shipped worlds,
# with ground-truth (oracle) and SGBM perception, BARN protocol; every tick scored against the true depth.
#   simnav sweep configs/sweeps/barn-perception.yaml --workers 2
name: barn-perception
configs: [../trials/barn.yaml]
# trial.device and trial.stuck_progress pin what its committed tables ran with (the project-machine
# profile, configs/devices/project-machine.yaml; progress as the straight-line distance to the goal).
set: [trial.stuck_progress=euclidean, trial.device=project-machine, trial.progress=false, trial.score_perception=true]
grid:
  perception.backend: [oracle, sgbm]
worlds: [barn:1, barn:14, barn:27, barn:40, barn:53, barn:65, barn:79, barn:92, barn:105, barn:118,
         barn:131, barn:143, barn:157, barn:170, barn:183, barn:196, barn:209, barn:221, barn:235, barn:248,
         office, warehouse, yard]
seeds: [0]
