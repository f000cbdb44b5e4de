# Device profile project-machine-epyc: the simulated compute time of each tick stage (simnav.trials.device).
# Written by simnav calibrate-device; rerun it to refresh.
name: project-machine-epyc
description: 'the project machine: 2-core AMD EPYC, no GPU, 2 threads'
source: '`simnav calibrate-device --out configs/devices/project-machine-epyc.yaml --description ''the project machine:
  2-core AMD EPYC, no GPU, 2 threads''` on AMD EPYC (2 CPUs), 2 thread(s), CPython 3.11.7, 2026-12-21; 20 frames
  of office, camera 448x256'
stages:
  planning:
    fixed_ms: 9.137
    ms_per:
      replans: 3.099
    error_ms: 0.812
  mapping:
    fixed_ms: 6.946
    ms_per:
      kvoxels: 7.763
    error_ms: 0.549
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 72.73
    error_ms: 0.112
  sgbm:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.045
    error_ms: 0.666
  stereovoxelnet/lifted:
    fixed_ms: 20.67
    ms_per:
      kactive_voxels: 1.822
    error_ms: 2.664
  stereovoxelnet/lifted-sgbm:
    fixed_ms: 24.7
    ms_per:
      kactive_voxels: 1.333
    error_ms: 3.963
  stereovoxelnet/lifted-sgbm-fast:
    fixed_ms: 18.38
    ms_per:
      kactive_voxels: 1.95
    error_ms: 2.867
  stereovoxelnet/lifted-sgbm-half:
    fixed_ms: 21.92
    ms_per:
      kactive_voxels: 1.473
    error_ms: 3.056
  stereovoxelnet/lifted-sgbm-separable:
    fixed_ms: 16.77
    ms_per:
      kactive_voxels: 1.494
    error_ms: 2.935
  stereovoxelnet/sim:
    fixed_ms: 0.0
    ms_per:
      gmacs: 35.39
      kactive_voxels: 5.41
    error_ms: 3.252
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.045
      megapixels: 72.73
