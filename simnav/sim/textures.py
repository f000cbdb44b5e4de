"""Seeded procedural textures (numpy only): noise, brick, wood-like planks, tiles and near-plain paint.

Every image is tileable (it wraps at its edges without a seam) because the builder repeats it on surfaces whose
UVs are in units of the surface's `scale_m`: one image covers scale_m x scale_m metres. Stereo matching needs
texture at all the scales a camera sees, so every pattern carries fractal noise on top of its structure, and
`strength` scales the whole contrast around the mean colour: 1 is rich texture, ~0.05 a nearly uniform wall.
"""

from __future__ import annotations

import colorsys

import numpy as np

from simnav.sim.world_spec import SurfaceSpec


def spectral_noise(size_px: int, rng: np.random.Generator, beta: float = 1.0, min_cycles: float = 1.0) -> np.ndarray:
    """Tileable fractal noise with a 1/f^beta amplitude spectrum.

    Args:
        size_px: the image is (size_px, size_px).
        rng: the random source.
        beta: spectral slope; 1 gives pink noise with detail at every scale, 2 smooth clouds.
        min_cycles: frequencies below this many cycles per image are removed (no large flat blotches).

    Returns:
        (size_px, size_px) float64 noise with zero mean and unit standard deviation.
    """
    fy = np.fft.fftfreq(size_px) * size_px
    fx = np.fft.rfftfreq(size_px) * size_px
    radius = np.hypot(fy[:, None], fx[None, :]).astype(np.float32)
    amplitude = np.where(radius >= min_cycles, np.maximum(radius, 1e-6) ** np.float32(-beta), np.float32(0.0))
    # Complex Gaussian coefficients give random phases and Rayleigh amplitudes; a real inverse FFT keeps it real.
    shape = amplitude.shape
    coeffs = amplitude * (rng.standard_normal(shape, dtype=np.float32)
                          + 1j * rng.standard_normal(shape, dtype=np.float32))
    field = np.fft.irfft2(coeffs, s=(size_px, size_px))
    std = field.std()
    return (field - field.mean()) / (std if std > 0 else 1.0)


def _cell_values(labels: np.ndarray, n_labels: int, rng: np.random.Generator) -> np.ndarray:
    """A random value in [-1, 1] per integer cell label, looked up per pixel."""
    return rng.uniform(-1.0, 1.0, n_labels)[labels]


def _brick(size: int, rng: np.random.Generator) -> np.ndarray:
    """Running-bond brick: 8 courses of 4 bricks per image, alternate courses offset by half a brick."""
    courses, per_course = 8, 4
    v, u = np.mgrid[0:size, 0:size] / size
    row = np.floor(v * courses).astype(int)
    shifted = (u * per_course + 0.5 * (row % 2)) % per_course
    col = np.floor(shifted).astype(int)
    brick_shade = _cell_values(row * per_course + col, courses * per_course, rng)
    # Mortar: distance to the nearest joint, in units of one brick height / width.
    dv = np.abs(v * courses - np.round(v * courses))
    du = np.abs(shifted - np.round(shifted)) * courses / per_course
    mortar = np.minimum(dv, du) < 0.07
    g = 0.6 * brick_shade + 0.45 * spectral_noise(size, rng, beta=0.9, min_cycles=4)
    return np.where(mortar, -1.6 + 0.2 * spectral_noise(size, rng, 0.5), g)


def _wood(size: int, rng: np.random.Generator) -> np.ndarray:
    """Planks along u with per-plank shade and wavy grain; board ends staggered so the image still tiles."""
    planks = 6
    v, u = np.mgrid[0:size, 0:size] / size
    plank = np.floor(v * planks).astype(int)
    end = rng.uniform(0.0, 1.0, planks)[plank]
    board = plank * 2 + ((u + end) % 1.0 < 0.5)
    shade = _cell_values(board, planks * 2, rng)
    warp = spectral_noise(size, rng, beta=2.0, min_cycles=1)
    grain = np.sin(2 * np.pi * (v * planks * 7 + 0.6 * warp))
    joints = (np.abs(v * planks - np.round(v * planks)) < 0.04) | (np.abs(((u + end) % 0.5) - 0.25) > 0.245)
    g = 0.5 * shade + 0.45 * grain + 0.35 * spectral_noise(size, rng, beta=0.8, min_cycles=8)
    return np.where(joints, -1.5, g)


def _tiles(size: int, rng: np.random.Generator) -> np.ndarray:
    """Square tiles (4 x 4 per image), each its own shade, grout lines between them, speckle on top."""
    n = 4
    v, u = np.mgrid[0:size, 0:size] / size
    label = np.floor(v * n).astype(int) * n + np.floor(u * n).astype(int)
    shade = _cell_values(label, n * n, rng)
    grout = (np.abs(v * n - np.round(v * n)) < 0.035) | (np.abs(u * n - np.round(u * n)) < 0.035)
    g = 0.7 * shade + 0.5 * spectral_noise(size, rng, beta=0.7, min_cycles=6)
    return np.where(grout, 1.8, g)


def _noise(size: int, rng: np.random.Generator) -> np.ndarray:
    """Fractal noise with blotches and fine speckle (concrete, asphalt, foliage, camouflage)."""
    return 0.8 * spectral_noise(size, rng, beta=1.2, min_cycles=1) + 0.6 * spectral_noise(size, rng, 0.4, 8)


def _plain(size: int, rng: np.random.Generator) -> np.ndarray:
    """Paint: faint roller marks and grain only; its strength is usually low."""
    return 0.7 * spectral_noise(size, rng, beta=0.3, min_cycles=16) + 0.5 * spectral_noise(size, rng, 1.5, 1)


_PATTERN_FIELDS = {"noise": _noise, "brick": _brick, "wood": _wood, "tiles": _tiles, "plain": _plain}


def _colourise(g: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """Map a scalar field (about zero mean, unit std) onto a palette: low values -> first colour, high -> last."""
    if len(colors) == 1:
        # One colour: modulate its brightness instead of blending between colours.
        return colors[0][None, None, :] * (1.0 + 0.45 * np.clip(g, -2.2, 2.2))[..., None]
    t = np.clip(0.5 + g / 3.0, 0.0, 1.0) * (len(colors) - 1)
    i = np.minimum(np.floor(t).astype(int), len(colors) - 2)
    w = (t - i)[..., None]
    return colors[i] * (1.0 - w) + colors[i + 1] * w


def make_texture(surface: SurfaceSpec, size_px: int, rng: np.random.Generator,
                 strength: float | None = None) -> np.ndarray:
    """Render one tileable texture image for a surface.

    Args:
        surface: pattern, colours, strength (scale_m is applied by the mesh UVs, not here).
        size_px: the image is (size_px, size_px); it covers surface.scale_m metres on each side.
        rng: the random source (the same state gives the same image).
        strength: overrides surface.strength when given (0..1).

    Returns:
        (size_px, size_px, 3) uint8 RGB image.
    """
    s = surface.strength if strength is None else float(strength)
    g = _PATTERN_FIELDS[surface.pattern](size_px, rng)
    colors = np.asarray(surface.colors, dtype=float)
    rgb = _colourise(g, colors)
    mean = rgb.reshape(-1, 3).mean(axis=0)
    out = mean + s * (rgb - mean)
    return np.clip(np.round(out * 255.0), 0, 255).astype(np.uint8)


def random_surface(rng: np.random.Generator, strength: float | None = None, scale_m: float | None = None,
                   patterns: tuple[str, ...] = ("noise", "brick", "wood", "tiles", "plain")) -> SurfaceSpec:
    """Draw a surface: pattern, 2-3 related colours and a strength where about a quarter are weakly textured.

    Args:
        rng: the random source.
        strength: fixed strength; None draws it (70% in 0.5..1, 30% in 0.03..0.3, plain paint always weak).
        scale_m: fixed pattern period (m); None draws it in 0.5..2 m.
        patterns: the patterns to choose from.
    """
    pattern = str(rng.choice(patterns))
    # Materials are mostly muted: low saturation, mid brightness, any hue; the colours vary around one base.
    hue, sat, val = rng.uniform(0.0, 1.0), rng.uniform(0.0, 0.55) ** 1.5, rng.uniform(0.3, 0.85)
    n_colors = int(rng.integers(2, 4))
    colors = []
    for _ in range(n_colors):
        rgb = colorsys.hsv_to_rgb((hue + rng.normal(0.0, 0.03)) % 1.0, float(np.clip(sat + rng.normal(0, 0.08), 0, 1)),
                                  float(np.clip(val + rng.normal(0.0, 0.15), 0.05, 0.95)))
        colors.append(tuple(float(c) for c in rgb))
    colors = tuple(colors)
    if strength is None:
        weak = pattern == "plain" or rng.random() < 0.3
        strength = float(rng.uniform(0.03, 0.3) if weak else rng.uniform(0.5, 1.0))
    if scale_m is None:
        scale_m = float(rng.uniform(0.5, 2.0))
    return SurfaceSpec(pattern=pattern, colors=colors, strength=strength, scale_m=scale_m)
