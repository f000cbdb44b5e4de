# Device profile project-machine-epyc-2: the simulated compute time of each tick stage (simnav.trials.device).
# Written by simnav calibrate-device; rerun it to refresh.
name: project-machine-epyc-2
description: 'the project machine: 2-core AMD EPYC, no GPU, 2 threads; stages timed round robin'
source: '`simnav calibrate-device --out configs/devices/project-machine-epyc-2.yaml --description ''the project
  machine: 2-core AMD EPYC, no GPU, 2 threads; stages timed round robin''` on AMD EPYC (2 CPUs), 2 thread(s), CPython
  3.11.7, 2026-12-21; 20 frames of office, camera 448x256, stages timed round robin'
stages:
  planning:
    fixed_ms: 6.174
    ms_per:
      replans: 4.681
    error_ms: 0.224
  mapping:
    fixed_ms: 6.997
    ms_per:
      kvoxels: 6.303
    error_ms: 1.225
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 70.62
    error_ms: 0.738
  sgbm:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.351
    error_ms: 2.638
  sgbm_evidence:
    fixed_ms: 1.292
    ms_per:
      mega_pixel_disparities: 1.472
    error_ms: 0.465
  stereovoxelnet/lifted:
    fixed_ms: 20.61
    ms_per:
      kactive_voxels: 1.206
    error_ms: 3.249
  stereovoxelnet/lifted-sgbm:
    fixed_ms: 24.17
    ms_per:
      kactive_voxels: 1.284
    error_ms: 3.174
  stereovoxelnet/lifted-sgbm-fast:
    fixed_ms: 17.06
    ms_per:
      kactive_voxels: 1.404
    error_ms: 3.006
  stereovoxelnet/lifted-sgbm-free:
    fixed_ms: 20.11
    ms_per:
      kactive_voxels: 1.236
    error_ms: 2.841
  stereovoxelnet/lifted-sgbm-half:
    fixed_ms: 22.62
    ms_per:
      kactive_voxels: 1.404
    error_ms: 2.98
  stereovoxelnet/lifted-sgbm-rows:
    fixed_ms: 16.86
    ms_per:
      kactive_voxels: 1.445
    error_ms: 2.498
  stereovoxelnet/lifted-sgbm-separable:
    fixed_ms: 19.28
    ms_per:
      kactive_voxels: 1.328
    error_ms: 2.647
  stereovoxelnet/sim:
    fixed_ms: 0.0
    ms_per:
      gmacs: 39.45
      kactive_voxels: 4.475
    error_ms: 2.717
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.351
      megapixels: 70.62
