# ZED2 at full VGA (WVGA 672x376): fx = fy = 266 px (the HD720 factory focal length 532 px scaled by 1/2,
# see docs/references.md [ZED2]), principal point at the image centre, baseline 0.12 m; HFOV 103 degrees.
# TinyRenderer draws a pair at this size in about 90 ms on 2 cores (benchmarks/render.py).
camera:
  width_px: 672
  height_px: 376
  fx_px: 266.0
  fy_px: 266.0
  cx_px: null
  cy_px: null
  baseline_m: 0.12
  near_m: 0.05
  far_m: 20.0
