# Device profile project-machine-epyc-3: the simulated compute time of each tick stage (simnav.trials.device).
# Written by simnav calibrate-device; rerun it to refresh.
name: project-machine-epyc-3
description: 'the project machine: 2-core AMD EPYC, no GPU, 2 threads; stages timed round robin, stage N included'
source: '`simnav calibrate-device --out configs/devices/project-machine-epyc-3.yaml --description ''the project
  machine: 2-core AMD EPYC, no GPU, 2 threads; stages timed round robin, stage N included'' --model lifted-sgbm-rows
  --model lifted-sgbm-narrow` on AMD EPYC (2 CPUs), 2 thread(s), CPython 3.11.7, 2026-12-21; 20 frames of office,
  camera 448x256, stages timed round robin'
stages:
  planning:
    fixed_ms: 11.39
    ms_per:
      replans: 7.384
    error_ms: 0.521
  mapping:
    fixed_ms: 7.132
    ms_per:
      kvoxels: 0.4853
    error_ms: 1.57
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 81.7
    error_ms: 1.003
  sgbm:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.881
    error_ms: 2.63
  sgbm_evidence:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 3.097
    error_ms: 0.66
  stereovoxelnet/lifted-sgbm-rows:
    fixed_ms: 21.82
    ms_per:
      kactive_voxels: 1.67
    error_ms: 2.182
  stereovoxelnet/lifted-sgbm-narrow:
    fixed_ms: 17.04
    ms_per:
      kactive_voxels: 1.65
    error_ms: 2.387
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.881
      megapixels: 81.7
