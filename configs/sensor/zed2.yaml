# ZED2-like sensor noise at VGA in indoor light (the SensorConfig defaults, stated explicitly).
# Read noise 2 grey levels; shot noise 2% of full scale at white (about 5 levels); the right eye's gain differs
# from the left's by 3% (std) and its offset by 2 levels per frame; half-pixel optical blur; 10% corner falloff.
sensor:
  noise_std: 2.0
  shot_noise: 0.02
  exposure_mismatch: 0.03
  brightness_offset_std: 2.0
  blur_sigma_px: 0.5
  vignetting: 0.1
