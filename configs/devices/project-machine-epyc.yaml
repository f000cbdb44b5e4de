# Device profile project-machine-epyc: the simulated compute time of each tick stage (simnav.trials.device).
# Written by simnav calibrate-device; rerun it to refresh.
name: project-machine-epyc
description: 'the project machine: 2-core AMD EPYC, no GPU, 2 threads'
source: '`simnav calibrate-device --out configs/devices/project-machine-epyc.yaml --description ''the project machine:
  2-core AMD EPYC, no GPU, 2 threads''` on AMD EPYC (2 CPUs), 2 thread(s), CPython 3.11.7, 2026-12-21; 20 frames
  of office, camera 448x256'
stages:
  planning:
    fixed_ms: 10.45
    ms_per:
      replans: 5.419
    error_ms: 1.254
  mapping:
    fixed_ms: 8.2
    ms_per:
      kvoxels: 7.868
    error_ms: 0.669
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 81.82
    error_ms: 0.114
  sgbm:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.533
    error_ms: 0.596
  sgbm_evidence:
    fixed_ms: 1.015
    ms_per:
      mega_pixel_disparities: 1.483
      megapixels: 14.06
    error_ms: 0.192
  stereovoxelnet/lifted:
    fixed_ms: 24.07
    ms_per:
      kactive_voxels: 1.846
    error_ms: 2.965
  stereovoxelnet/lifted-sgbm:
    fixed_ms: 29.69
    ms_per:
      kactive_voxels: 1.917
    error_ms: 3.171
  stereovoxelnet/lifted-sgbm-fast:
    fixed_ms: 22.25
    ms_per:
      kactive_voxels: 1.771
    error_ms: 2.141
  stereovoxelnet/lifted-sgbm-half:
    fixed_ms: 27.61
    ms_per:
      kactive_voxels: 1.676
    error_ms: 4.822
  stereovoxelnet/lifted-sgbm-rows:
    fixed_ms: 20.55
    ms_per:
      kactive_voxels: 1.451
    error_ms: 2.283
  stereovoxelnet/lifted-sgbm-separable:
    fixed_ms: 23.5
    ms_per:
      kactive_voxels: 1.336
    error_ms: 4.8
  stereovoxelnet/sim:
    fixed_ms: 0.0
    ms_per:
      gmacs: 30.53
      kactive_voxels: 8.044
    error_ms: 4.096
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.533
      megapixels: 81.82
