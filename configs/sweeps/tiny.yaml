# Four short trials (two early-exit policies x two seeds in one procedural cluttered world) at a small camera size:
# a smoke test of the sweep machinery that takes seconds, e.g.
#   simnav sweep configs/sweeps/tiny.yaml --workers 2
#   simnav sweep configs/sweeps/tiny.yaml --executor ray
# The fixed latency keeps wall-clock time out of the dynamics, so every executor gives the same metrics.
name: tiny
set: [trial.progress=false, perception.backend=oracle, trial.latency=fixed, trial.latency_fixed_s=0.05,
      trial.timeout_s=2, camera.width_px=160, camera.height_px=96, camera.fx_px=67, camera.fy_px=67,
      occupancy.n_voxels=32, occupancy.voxel_size_m=0.2, occupancy.y_min_m=-6.2, occupancy.x_min_m=-3.2,
      world.texture_px=64]
grid:
  early_exit.policy: [always-full, hysteresis]
worlds: ["random:cluttered:2"]
seeds: [0, 1]
