"""Renderer parity: make an EGL image look like TinyRenderer's image of the same scene (numpy and OpenCV).

pybullet's two rasterisers shade the same scene differently, and the EGL plugin ignores most of the lighting
arguments of getCameraImage. Measured on pybullet 3.2.7 (white spheres lit from six directions, every pixel within
one grey level of these formulas; tests/sim/test_parity.py):

- TinyRenderer, world-frame unit normal n, unit light direction l, r = 2 (n.l) n - l:
  c = texel * (ambient + (diffuse * max(n.l, 0) + specular * max(r_z, 0)^2) * light_colour), floored to 8 bits.
  The specular exponent is 2 because meshes carry no specular map, and r_z is the world z of r, not the view
  direction, so the highlight does not move with the camera.
- EGL (pybullet's GLInstancingRenderer shadow-map shader): i = 0.5 + 0.5 n.l, times 0.7 where n.l < 0 (the
  surface faces away from the light and falls in its own shadow map), then c = texel * (0.5 + 0.5 i).
  Ambient, diffuse, specular coefficients and the light colour are ignored; only the light direction is used.
- Background: TinyRenderer clears to white (255, 255, 255); the EGL plugin to (0.7, 0.7, 0.8) = (178, 178, 204).

`match_tiny` undoes EGL's shading and applies TinyRenderer's, per pixel, from surface normals estimated from the
depth buffer, and paints the background white. What it cannot undo is inherent to the rasterisers (see
docs/results/renderers.md): EGL samples textures with trilinear mipmapping, TinyRenderer takes the nearest texel
with no filtering, so finely textured surfaces far away differ pixel by pixel (EGL shows the local average,
TinyRenderer one aliased texel); edges of objects and facet normals of curved meshes differ by a pixel or a few
grey levels.
"""

from __future__ import annotations

import cv2
import numpy as np

from simnav.types import CameraModel, Lighting

#: The colour TinyRenderer leaves where nothing was hit (RGB, 8 bit).
TINY_BACKGROUND_RGB = (255, 255, 255)
#: The colour pybullet's EGL plugin clears to (glClearColor(0.7, 0.7, 0.8)), RGB 8 bit.
EGL_BACKGROUND_RGB = (178, 178, 204)
#: EGL's fixed ambient term and the factor its shadow map applies to surfaces facing away from the light.
_EGL_AMBIENT = 0.5
_EGL_SELF_SHADOW = 0.7


def unit_light(lighting: Lighting) -> np.ndarray:
    """(3,) float32 unit vector from the scene towards the light, in the world frame."""
    d = np.asarray(lighting.direction, dtype=np.float32)
    return d / np.float32(max(float(np.linalg.norm(d)), 1e-12))


def normals_from_depth(depth_m: np.ndarray, camera: CameraModel, world_R_cam: np.ndarray) -> np.ndarray:
    """World-frame unit surface normals from a metric z-depth image.

    Args:
        depth_m: (H, W) z-depth (m) in the camera's OpenCV optical frame.
        camera: intrinsics of the image.
        world_R_cam: (3, 3) rotation of the optical frame in the world.

    Returns:
        (H, W, 3) float32 unit normals in the world frame, oriented towards the camera (see `camera_normals`).
    """
    n = np.stack(camera_normals(depth_m, camera), axis=-1)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), np.float32(1e-12))
    return n @ np.asarray(world_R_cam, dtype=np.float32).T


def camera_normals(depth_m: np.ndarray, camera: CameraModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unnormalised surface normals in the optical frame from a z-depth image, as three (H, W) float32 planes.

    With P = z (x, y, 1), x = (u - cx) / fx, y = (v - cy) / fy, the cross product of the tangents dP/du and dP/dv
    is proportional to (gx, gy, -(gx x + gy y + z)) with gx = fx dz/du and gy = fy dz/dv, which points at the camera
    (its dot product with P is -z^2). Each derivative is the forward or the backward difference, whichever is
    smaller, so a pixel beside an object's edge uses the surface it lies on, not the jump to what is behind.
    One-sided differences are first-order: a plane seen at a slant gets its normal to about 0.01 (less than half
    a grey level of shading); curved meshes get the normal of the facet under the pixel.

    Args:
        depth_m: (H, W) z-depth (m).
        camera: intrinsics of the image.

    Returns:
        (nx, ny, nz), each (H, W) float32.
    """
    z = np.asarray(depth_m, dtype=np.float32)
    h, w = z.shape
    gx = _smaller_difference(z, axis=1)
    gy = _smaller_difference(z, axis=0)
    gx *= np.float32(camera.fx_px)
    gy *= np.float32(camera.fy_px)
    xn = ((np.arange(w, dtype=np.float32) - np.float32(camera.cx_px)) / np.float32(camera.fx_px))[None, :]
    yn = ((np.arange(h, dtype=np.float32) - np.float32(camera.cy_px)) / np.float32(camera.fy_px))[:, None]
    nz = gx * xn
    nz += gy * yn
    nz += z
    np.negative(nz, out=nz)
    return gx, gy, nz


def _smaller_difference(z: np.ndarray, axis: int) -> np.ndarray:
    """(H, W) derivative of `z` along `axis`: the forward or the backward difference, whichever is smaller.

    The first and last pixel along the axis have one neighbour only and take the difference to it.
    """
    zt = z if axis == 1 else z.T
    step = zt[:, 1:] - zt[:, :-1]
    out = np.empty_like(zt)
    mag = np.abs(step)
    np.copyto(out[:, 1:-1], step[:, :-1])
    np.copyto(out[:, 1:-1], step[:, 1:], where=mag[:, 1:] <= mag[:, :-1])
    out[:, 0] = step[:, 0]
    out[:, -1] = step[:, -1]
    return out if axis == 1 else np.ascontiguousarray(out.T)


def tiny_shading(d: np.ndarray, n_z: np.ndarray, lighting: Lighting) -> np.ndarray:
    """TinyRenderer's shading factor (the texel is multiplied by it), per pixel and channel.

    Args:
        d: (...) cosine between the world-frame unit normal and the unit light direction.
        n_z: (...) world z of the unit normal.
        lighting: the lighting passed to getCameraImage.

    Returns:
        (..., 3) float32: ambient + (diffuse max(d, 0) + specular max(r_z, 0)^2) * light colour, r_z = 2 d n_z - l_z.
    """
    colour = np.asarray(lighting.color, dtype=np.float32)
    return np.float32(lighting.ambient) + _tiny_lit(d, n_z, lighting)[..., None] * colour


def _tiny_lit(d: np.ndarray, n_z: np.ndarray, lighting: Lighting) -> np.ndarray:
    """TinyRenderer's light-dependent term before the light colour: diffuse max(d, 0) + specular max(r_z, 0)^2."""
    r_z = np.float32(2.0) * d * n_z
    r_z -= unit_light(lighting)[2]
    np.maximum(r_z, 0, out=r_z)
    lit = r_z * r_z
    lit *= np.float32(lighting.specular)
    lit += np.float32(lighting.diffuse) * np.maximum(d, 0)
    return lit


def egl_shading(d: np.ndarray) -> np.ndarray:
    """The EGL plugin's shading factor (grey: it ignores the light colour and the coefficients).

    Args:
        d: (...) cosine between the world-frame unit normal and the unit light direction.

    Returns:
        (...) float32 factors in [0.5, 1]: 0.5 + 0.5 i, i = 0.5 + 0.5 d, times 0.7 where d < 0.
    """
    d = np.clip(d, -1.0, 1.0).astype(np.float32)
    i = np.float32(0.5) * d + np.float32(0.5)
    i = np.where(d < 0, np.float32(_EGL_SELF_SHADOW) * i, i)
    return np.float32(_EGL_AMBIENT) + np.float32(1.0 - _EGL_AMBIENT) * i


def match_tiny(rgb: np.ndarray, depth_m: np.ndarray, hit: np.ndarray, camera: CameraModel, world_T_cam: np.ndarray,
               lighting: Lighting) -> np.ndarray:
    """An EGL image reshaded to TinyRenderer's light model and background.

    Args:
        rgb: (H, W, 3) uint8 image rendered by the EGL plugin.
        depth_m: (H, W) metric z-depth of the same render (m).
        hit: (H, W) bool, True where a surface was hit (False: background).
        camera: intrinsics of the image.
        world_T_cam: (4, 4) pose of its optical frame in the world.
        lighting: the lighting both renderers were given.

    Returns:
        (H, W, 3) uint8 image: texel * TinyRenderer's shading where hit, TINY_BACKGROUND_RGB elsewhere.
    """
    nx, ny, nz = camera_normals(depth_m, camera)
    # Only two world-frame quantities are needed, n.l and n_z: take them in the optical frame (R^T l, R^T e_z)
    # rather than rotating every normal.
    cam_R_world = np.asarray(world_T_cam, dtype=np.float32)[:3, :3].T
    l_cam = cam_R_world @ unit_light(lighting)
    up_cam = cam_R_world[:, 2]
    inv_norm = nx * nx
    inv_norm += ny * ny
    inv_norm += nz * nz
    np.sqrt(inv_norm, out=inv_norm)
    np.maximum(inv_norm, np.float32(1e-12), out=inv_norm)
    np.reciprocal(inv_norm, out=inv_norm)
    d = (nx * l_cam[0] + ny * l_cam[1] + nz * l_cam[2]) * inv_norm
    n_z = (nx * up_cam[0] + ny * up_cam[1] + nz * up_cam[2]) * inv_norm
    # gain_c = (ambient + lit * colour_c) / egl; built per channel as 2-D planes (cheaper than broadcasting).
    egl = egl_shading(d)
    lit = _tiny_lit(d, n_z, lighting)
    lit /= egl
    ambient = np.float32(lighting.ambient) / egl
    gain = cv2.merge([ambient + lit * np.float32(c) for c in lighting.color])
    gain *= rgb
    # TinyRenderer truncates its float colour to an integer; astype truncates the same way after the clip.
    np.clip(gain, 0, 255, out=gain)
    image = gain.astype(np.uint8)
    image[~hit] = TINY_BACKGROUND_RGB
    return image
