# Device profile project-machine-epyc-4: the simulated compute time of each tick stage (simnav.trials.device).
# Written by simnav calibrate-device; rerun it to refresh.
name: project-machine-epyc-4
description: 'the project machine: 2-core AMD EPYC, no GPU, 2 threads; every shipped preset, stages timed round
  robin'
source: '`simnav calibrate-device --out configs/devices/project-machine-epyc-4.yaml --description ''the project
  machine: 2-core AMD EPYC, no GPU, 2 threads; every shipped preset, stages timed round robin''` on AMD EPYC (2
  CPUs), 2 thread(s), CPython 3.11.7, 2026-12-21; 20 frames of office, camera 448x256, stages timed round robin'
stages:
  planning:
    fixed_ms: 5.784
    ms_per:
      replans: 3.188
    error_ms: 0.122
  mapping:
    fixed_ms: 4.29
    ms_per:
      kvoxels: 4.213
    error_ms: 0.762
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 48.19
    error_ms: 0.19
  sgbm:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 1.455
    error_ms: 0.717
  sgbm_evidence:
    fixed_ms: 0.8229
    ms_per:
      mega_pixel_disparities: 0.8946
    error_ms: 0.135
  stereovoxelnet/lifted:
    fixed_ms: 14.19
    ms_per:
      kactive_voxels: 1.051
    error_ms: 1.48
  stereovoxelnet/lifted-sgbm:
    fixed_ms: 17.98
    ms_per:
      kactive_voxels: 1.237
    error_ms: 2.278
  stereovoxelnet/lifted-sgbm-fast:
    fixed_ms: 12.03
    ms_per:
      kactive_voxels: 0.9563
    error_ms: 1.827
  stereovoxelnet/lifted-sgbm-free:
    fixed_ms: 12.78
    ms_per:
      kactive_voxels: 1.157
    error_ms: 2.348
  stereovoxelnet/lifted-sgbm-half:
    fixed_ms: 16.47
    ms_per:
      kactive_voxels: 1.102
    error_ms: 1.993
  stereovoxelnet/lifted-sgbm-narrow:
    fixed_ms: 9.902
    ms_per:
      kactive_voxels: 0.8583
    error_ms: 1.358
  stereovoxelnet/lifted-sgbm-rows:
    fixed_ms: 12.66
    ms_per:
      kactive_voxels: 0.9476
    error_ms: 2.103
  stereovoxelnet/lifted-sgbm-separable:
    fixed_ms: 13.96
    ms_per:
      kactive_voxels: 0.9768
    error_ms: 1.914
  stereovoxelnet/sim:
    fixed_ms: 0.0
    ms_per:
      gmacs: 26.8
      kactive_voxels: 3.019
    error_ms: 1.298
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 1.455
      megapixels: 48.19
