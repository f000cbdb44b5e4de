# Device profile paper-desktop: the simulated compute time of each tick stage (simnav.trials.device).
# Written by python benchmarks/paper_desktop_profile.py; rerun it to refresh.
name: paper-desktop
description: the StereoVoxelNet paper's desktop CPU (Intel i7-12700K)
source: 'benchmarks/paper_desktop_profile.py: the paper''s DrivingStereo table (network 17.31 GMACs in 0.55 s, SGBM
  0.08 s at 400x880); other stages project-machine x 0.861'
stages:
  planning:
    fixed_ms: 11.03
    ms_per:
      replans: 3.791
  mapping:
    fixed_ms: 7.791
    ms_per:
      kvoxels: 7.938
  oracle:
    fixed_ms: 0.0
    ms_per:
      megapixels: 181.6
  sgbm:
    fixed_ms: 0.0
    ms_per:
      megapixels: 227.3
  stereovoxelnet/lifted:
    fixed_ms: 0.0
    ms_per:
      gmacs: 38.16
      kactive_voxels: 1.783
  stereovoxelnet/sim:
    fixed_ms: 0.0
    ms_per:
      gmacs: 31.77
  plugin:
    fixed_ms: 0.0
    ms_per:
      mega_pixel_disparities: 4.098
      megapixels: 181.6
      gmacs: 38.16
