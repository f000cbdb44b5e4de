# Device profile project-machine: the simulated compute time of each tick stage (simnav.trials.device).
# Written by simnav calibrate-device; rerun it to refresh.
name: project-machine
description: 'the project machine: 2-core Intel Xeon @ 2.60GHz, no GPU, 2 threads'
source: '`simnav calibrate-device --out configs/devices/project-machine.yaml --description ''the project machine:
  2-core Intel Xeon @ 2.60GHz, no GPU, 2 threads''` on Intel(R) Xeon(R) Processor @ 2.60GHz (2 CPUs), 2 thread(s),
  CPython 3.11.7, 2026-12-17; 20 frames of office, camera 448x256'
stages:
  planning:
    fixed_ms: 12.81
    ms_per:
      replans: 4.404
    error_ms: 0.655
  mapping:
    fixed_ms: 9.05
    ms_per:
      kvoxels: 9.221
    error_ms: 0.938
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 210.9
    error_ms: 0.791
  sgbm:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 4.761
    error_ms: 0.599
  stereovoxelnet/lifted:
    fixed_ms: 0.0
    ms_per:
      gmacs: 44.33
      kactive_voxels: 2.071
    error_ms: 5.241
  stereovoxelnet/sim:
    fixed_ms: 0.0
    ms_per:
      gmacs: 36.91
      kactive_voxels: 11.35
    error_ms: 3.637
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 4.761
      megapixels: 210.9
      gmacs: 44.33
