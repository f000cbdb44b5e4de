"""Photometric sensor model: what a real stereo camera adds to the renderer's perfect images.

The stages follow the light path: lens (vignetting, then optical blur), exposure (the right eye's gain and offset
differ from the left's by a random amount drawn per frame, as two auto-exposed sensors do), sensor noise (read
noise plus signal-dependent shot noise) and 8-bit quantisation. Every random number comes from the generator the
model is given, so the same seed gives the same images.
"""

from __future__ import annotations

import cv2
import numpy as np

from simnav.config import SensorConfig
from simnav.errors import SimnavError


class SensorModel:
    """Applies the configured photometric effects to a rendered stereo pair.

    With every strength 0 (the `ideal` preset) `apply` returns its inputs unchanged.
    """

    def __init__(self, cfg: SensorConfig, rng: np.random.Generator) -> None:
        """Create the model.

        Args:
            cfg: effect strengths (see SensorConfig for units).
            rng: the only source of randomness (seeded by the caller).
        """
        self.cfg = cfg
        self._rng = rng
        self._vignette_cache: dict[tuple[int, int], np.ndarray] = {}

    @property
    def is_identity(self) -> bool:
        """True when every effect is off, so `apply` returns the images unchanged."""
        c = self.cfg
        return not any((c.noise_std, c.shot_noise, c.exposure_mismatch, c.brightness_offset_std, c.blur_sigma_px,
                        c.vignetting))

    def vignette(self, height_px: int, width_px: int) -> np.ndarray:
        """(H, W, 1) float32 gain: 1 at the image centre, 1 - vignetting at the corners (cos^4-like falloff)."""
        key = (height_px, width_px)
        mask = self._vignette_cache.get(key)
        if mask is None:
            v = (np.arange(height_px, dtype=np.float32) - (height_px - 1) / 2) / ((height_px - 1) / 2 or 1.0)
            u = (np.arange(width_px, dtype=np.float32) - (width_px - 1) / 2) / ((width_px - 1) / 2 or 1.0)
            r2 = (u[None, :] ** 2 + v[:, None] ** 2) / 2.0     # 0 at the centre, 1 at the corners
            mask = (1.0 - self.cfg.vignetting * r2 ** 2)[..., None].astype(np.float32)
            self._vignette_cache[key] = mask
        return mask

    def draw_exposure(self) -> tuple[float, float]:
        """The right eye's (gain, offset in grey levels) relative to the left for one frame."""
        gain = 1.0 + self.cfg.exposure_mismatch * float(self._rng.standard_normal())
        offset = self.cfg.brightness_offset_std * float(self._rng.standard_normal())
        return max(gain, 0.0), offset

    def apply(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Degrade a rendered pair.

        Args:
            left: (H, W, 3) uint8 left image.
            right: (H, W, 3) uint8 right image (same shape).

        Returns:
            (left, right) as (H, W, 3) uint8; the inputs themselves when the model is the identity.

        Raises:
            SimnavError: if the images are not (H, W, 3) uint8 of the same shape.
        """
        for name, img in (("left", left), ("right", right)):
            if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                raise SimnavError(f"sensor model: {name} image must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
        if left.shape != right.shape:
            raise SimnavError(f"sensor model: left {left.shape} and right {right.shape} differ in shape")
        if self.is_identity:
            return left, right
        # Draw the per-frame exposure before the per-pixel noise so the stream order is fixed.
        gain, offset = self.draw_exposure()
        return self._degrade(left, 1.0, 0.0), self._degrade(right, gain, offset)

    def _degrade(self, img: np.ndarray, gain: float, offset: float) -> np.ndarray:
        c = self.cfg
        x = img.astype(np.float32)
        if c.vignetting:
            x *= self.vignette(img.shape[0], img.shape[1])
        if c.blur_sigma_px:
            x = cv2.GaussianBlur(x, (0, 0), sigmaX=c.blur_sigma_px, borderType=cv2.BORDER_REFLECT)
        if gain != 1.0 or offset:
            x = x * np.float32(gain) + np.float32(offset)
        if c.noise_std or c.shot_noise:
            # Read noise and shot noise add in variance; shot_noise is the relative std at full scale (255),
            # i.e. std = shot_noise * sqrt(255 * I) for a grey level I.
            var = np.float32(c.shot_noise ** 2 * 255.0) * np.maximum(x, 0.0) + np.float32(c.noise_std ** 2)
            x += np.sqrt(var) * self._rng.standard_normal(x.shape, dtype=np.float32)
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)
