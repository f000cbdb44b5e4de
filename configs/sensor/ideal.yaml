# Ideal sensor: the renderer's images unchanged (no noise, no exposure mismatch, no blur, no vignetting).
# Use for oracle checks and for measuring what the sensor model costs a stereo method.
sensor:
  noise_std: 0.0
  shot_noise: 0.0
  exposure_mismatch: 0.0
  brightness_offset_std: 0.0
  blur_sigma_px: 0.0
  vignetting: 0.0
