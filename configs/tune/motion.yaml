# Tune the `motion` early-exit policy of StereoVoxelNet (how far the robot drives or turns before it perceives
# again) on BARN worlds of rising density (BARN protocol): minimise perception GMAC per simulated second,
# maximise success, minimise collisions per trial.
#   simnav tune configs/tune/motion.yaml --trials 40 --workers 2
# Run it again to add trials to the same study (results/tune/motion/study.db). Needs the trained network.
name: motion
configs: [../trials/barn.yaml]
# The paper network (perception.model=sim), as in the tables of this sweep in docs/results/.
set: [perception.model=sim, perception.backend=stereovoxelnet, early_exit.policy=motion, trial.progress=false, trial.latency=measured]
params:
  early_exit.refresh_distance_m: {type: float, low: 0.05, high: 1.0}
  early_exit.refresh_distance_near_m: {type: float, low: 0.02, high: 0.5}
  early_exit.refresh_yaw_rad: {type: float, low: 0.02, high: 0.5}
  early_exit.max_skip_ticks: {type: int, low: 0, high: 30}
worlds: [barn:1, barn:40, barn:79, barn:118, barn:157, barn:196, barn:235, barn:283]
seeds: [0, 1]
trials: 20
sampler: tpe
seed: 0
