# Tune the hysteresis early-exit policy of StereoVoxelNet on BARN worlds of rising density (BARN protocol):
# minimise perception GMAC per simulated second, maximise success, minimise collisions per trial.
#   simnav tune configs/tune/hysteresis.yaml --trials 40 --workers 2
# Run it again to add trials to the same study (results/tune/hysteresis/study.db); start more processes with the
# same --storage to share the work. Needs the trained network (perception.checkpoint or the shipped weights).
name: hysteresis
configs: [../trials/barn.yaml]
# The paper network (perception.model=sim), as in the tables of this sweep in docs/results/.
set: [perception.model=sim, perception.backend=stereovoxelnet, early_exit.policy=hysteresis, trial.progress=false,
      trial.latency=measured]
params:
  early_exit.clear_ticks_to_coarsen: {type: int, low: 1, high: 10}
  early_exit.lookahead_s: {type: float, low: 0.0, high: 4.0}
  early_exit.min_lookahead_m: {type: float, low: 0.5, high: 3.0}
  early_exit.skip_ticks_when_clear: {type: int, low: 0, high: 10}
  early_exit.min_level: {type: categorical, choices: [1, 2, 3]}
worlds: [barn:1, barn:40, barn:79, barn:118, barn:157, barn:196, barn:235, barn:283]
seeds: [0, 1]
trials: 20
sampler: tpe
seed: 0
