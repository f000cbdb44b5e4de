"""Photometric sensor model: what a real stereo camera adds to the renderer's perfect images.

The stages follow the light path: lens (vignetting, then optical blur), exposure (the right eye's gain and offset
differ from the left's by a random amount drawn per frame, as two auto-exposed sensors do), sensor noise (read
noise plus signal-dependent shot noise) and 8-bit quantisation. Every random number comes from the generator the
model is given, so the same seed gives the same images.

Drawing fresh Gaussian noise for every pixel of both eyes costs more than the rest of the render post-processing
together (about 4 ms per 448x256 image), so each eye keeps a bank of unit Gaussian noise, drawn once from the
generator with a margin around the image size, and every frame uses a crop at a random offset. Left and right
banks are independent, so the noise of the two eyes never correlates at any disparity; consecutive frames of one
eye are shifted copies of each other, which single-frame stereo cannot see.
"""

from __future__ import annotations

import cv2
import numpy as np

from simnav.config import SensorConfig
from simnav.errors import SimnavError

# Margin of the per-eye noise banks beyond the image size (px): (margin + 1)^2 distinct crops per eye.
_NOISE_MARGIN_PX = 96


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
        self._vignette_cache: dict[tuple[int, int, int], np.ndarray] = {}
        self._workspaces: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._noise_banks: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray]] = {}

    @property
    def is_identity(self) -> bool:
        """True when every effect is off, so `apply` returns the images unchanged."""
        c = self.cfg
        return not any((c.noise_std, c.shot_noise, c.exposure_mismatch, c.brightness_offset_std, c.blur_sigma_px,
                        c.vignetting))

    def vignette(self, height_px: int, width_px: int, channels: int = 1) -> np.ndarray:
        """(H, W, channels) float32 gain: 1 at the image centre, 1 - vignetting at the corners (r^4 falloff)."""
        key = (height_px, width_px, channels)
        mask = self._vignette_cache.get(key)
        if mask is None:
            v = (np.arange(height_px, dtype=np.float32) - (height_px - 1) / 2) / ((height_px - 1) / 2 or 1.0)
            u = (np.arange(width_px, dtype=np.float32) - (width_px - 1) / 2) / ((width_px - 1) / 2 or 1.0)
            r2 = (u[None, :] ** 2 + v[:, None] ** 2) / 2.0     # 0 at the centre, 1 at the corners
            mask = (1.0 - self.cfg.vignetting * r2 ** 2).astype(np.float32)
            # Stored per channel count: numpy multiplies equal shapes 3x faster than it broadcasts.
            mask = np.ascontiguousarray(np.repeat(mask[..., None], channels, axis=2))
            self._vignette_cache[key] = mask
        return mask

    def noise(self, shape: tuple[int, ...], eye: int) -> np.ndarray:
        """(H, W, C) float32 unit Gaussian noise for one image of `eye` (0 left, 1 right), a view into its bank."""
        h, w, ch = shape
        banks = self._noise_banks.get((h, w, ch))
        if banks is None:
            pad = _NOISE_MARGIN_PX
            banks = (self._rng.standard_normal((h + pad, w + pad, ch), dtype=np.float32),
                     self._rng.standard_normal((h + pad, w + pad, ch), dtype=np.float32))
            self._noise_banks[(h, w, ch)] = banks
        dy, dx = self._rng.integers(0, _NOISE_MARGIN_PX + 1, 2)
        return banks[eye][dy:dy + h, dx:dx + w]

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
        return self._degrade(left, 1.0, 0.0, 0), self._degrade(right, gain, offset, 1)

    def _workspace(self, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Two reusable float32 buffers of `shape`.

        Fresh image-sized arrays cost a page fault per 4 KiB, which made every operation several times slower
        than the arithmetic itself.
        """
        ws = self._workspaces.get(shape)
        if ws is None:
            ws = (np.empty(shape, np.float32), np.empty(shape, np.float32))
            self._workspaces[shape] = ws
        return ws

    def _degrade(self, img: np.ndarray, gain: float, offset: float, eye: int) -> np.ndarray:
        c = self.cfg
        x, tmp = self._workspace(img.shape)
        # Blurring the 8-bit image first rounds the clean image to whole grey levels before any noise is added,
        # which no stereo matcher can see, and is 3x cheaper than blurring floats.
        if c.blur_sigma_px:
            img = cv2.GaussianBlur(img, (0, 0), sigmaX=c.blur_sigma_px, borderType=cv2.BORDER_REFLECT)
        if c.vignetting:
            np.multiply(img, self.vignette(*img.shape), out=x)
        else:
            np.copyto(x, img)
        if gain != 1.0:
            x *= np.float32(gain)
        if offset:
            x += np.float32(offset)
        if c.shot_noise:
            # Read noise and shot noise add in variance; shot_noise is the relative std at full scale (255),
            # i.e. std = shot_noise * sqrt(255 * I) for a grey level I.
            np.maximum(x, np.float32(0.0), out=tmp)
            tmp *= np.float32(c.shot_noise ** 2 * 255.0)
            tmp += np.float32(c.noise_std ** 2)
            np.sqrt(tmp, out=tmp)
            tmp *= self.noise(x.shape, eye)
            x += tmp
        elif c.noise_std:
            np.multiply(self.noise(x.shape, eye), np.float32(c.noise_std), out=tmp)
            x += tmp
        # cv2's conversion rounds to nearest and saturates at 255; clamping at 0 first makes its "Abs" a no-op.
        np.maximum(x, np.float32(0.0), out=x)
        return cv2.convertScaleAbs(x)
