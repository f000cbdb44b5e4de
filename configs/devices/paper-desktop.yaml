# Device profile paper-desktop: the simulated compute time of each tick stage (simnav.trials.device).
# Written by python benchmarks/paper_desktop_profile.py; rerun it to refresh.
name: paper-desktop
description: the StereoVoxelNet paper's desktop CPU (Intel i7-12700K)
source: 'benchmarks/paper_desktop_profile.py: the paper''s DrivingStereo table (network 17.31 GMACs in 0.55 s, SGBM
  0.08 s at 400x880); other stages project-machine x 0.655'
stages:
  planning:
    fixed_ms: 11.34
    ms_per:
      replans: 4.482
  mapping:
    fixed_ms: 5.784
    ms_per:
      kvoxels: 6.658
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 129.0
  sgbm:
    fixed_ms: 0.0
    ms_per:
      megapixels: 227.3
  stereovoxelnet/lifted:
    fixed_ms: 0.0
    ms_per:
      gmacs: 38.17
      kactive_voxels: 1.781
  stereovoxelnet/sim:
    fixed_ms: 0.0
    ms_per:
      gmacs: 31.77
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 2.93
      megapixels: 129.0
      gmacs: 38.17
