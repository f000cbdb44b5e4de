# Device profile project-machine: the simulated compute time of each tick stage (simnav.trials.device).
# Written by simnav calibrate-device; rerun it to refresh.
name: project-machine
description: 'the project machine: 2-core Intel Xeon @ 2.60GHz, no GPU, 2 threads'
source: '`simnav calibrate-device --out configs/devices/project-machine.yaml --description ''the project machine:
  2-core Intel Xeon @ 2.60GHz, no GPU, 2 threads''` on Intel(R) Xeon(R) Processor @ 2.60GHz (2 CPUs), 2 thread(s),
  CPython 3.11.7, 2026-12-17; 20 frames of office, camera 448x256'
stages:
  planning:
    fixed_ms: 17.32
    ms_per:
      replans: 6.846
    error_ms: 1.926
  mapping:
    fixed_ms: 8.835
    ms_per:
      kvoxels: 10.17
    error_ms: 0.917
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 197.1
    error_ms: 0.76
  sgbm:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 4.476
    error_ms: 2.663
  stereovoxelnet/lifted:
    fixed_ms: 0.0
    ms_per:
      gmacs: 58.3
      kactive_voxels: 2.72
    error_ms: 4.771
  stereovoxelnet/sim:
    fixed_ms: 51.39
    ms_per:
      kactive_voxels: 4.235
    error_ms: 6.569
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 4.476
      megapixels: 197.1
      gmacs: 58.3
