"""Physics clients: one headless pybullet client per environment, passed explicitly everywhere.

There is no global client: every pybullet call in simnav names its `physicsClientId`, so several environments can
live in one process without seeing each other's bodies.
"""

from __future__ import annotations

import functools
import logging
import pkgutil

import pybullet as p

from simnav.errors import SimnavError

log = logging.getLogger(__name__)

RENDERERS = ("tiny", "egl")
#: What `camera.renderer` may say: a renderer, or "auto" (EGL where its plugin loads, else TinyRenderer).
RENDERER_CHOICES = ("auto", *RENDERERS)


def renderer_flag(renderer: str) -> int:
    """The `getCameraImage(renderer=...)` constant for a renderer name ("tiny" or "egl")."""
    if renderer == "tiny":
        return p.ER_TINY_RENDERER
    if renderer == "egl":
        return p.ER_BULLET_HARDWARE_OPENGL
    raise SimnavError(f"unknown renderer {renderer!r}; choose one of {', '.join(RENDERERS)}")


def resolve_renderer(renderer: str) -> str:
    """The renderer that `renderer` names: "tiny" and "egl" as they are, "auto" as `auto_renderer()`.

    Raises:
        SimnavError: for a name that is neither a renderer nor "auto".
    """
    if renderer == "auto":
        return auto_renderer()
    renderer_flag(renderer)
    return renderer


@functools.cache
def auto_renderer() -> str:
    """The renderer "auto" stands for: "egl" where pybullet's EGL plugin loads, else "tiny" (logged once).

    Whether the plugin loads is a fact of the machine, so it is probed once per process (a throw-away DIRECT client)
    and remembered: a sweep or a data generator resolving "auto" for every trial or world pays for one probe and
    says once which renderer it picked.
    """
    client = p.connect(p.DIRECT)
    if client < 0:
        raise SimnavError("could not open a pybullet DIRECT client")
    try:
        _load_egl(client)
    except SimnavError as exc:
        log.info("camera.renderer auto: using tiny (TinyRenderer): %s", exc)
        return "tiny"
    finally:
        p.disconnect(physicsClientId=client)
    log.info("camera.renderer auto: using egl (the EGL renderer plugin loads; images are matched to "
             "TinyRenderer's, docs/results/renderers.md)")
    return "egl"


def _load_egl(client: int) -> None:
    """Load pybullet's EGL renderer plugin into `client` so ER_BULLET_HARDWARE_OPENGL works headless."""
    # The leading underscore matters: "eglRendererPlugin" without it resolves to a different build (docs/references.md
    # [pybullet]).
    loader = pkgutil.get_loader("eglRenderer")
    if loader is None or not hasattr(loader, "get_filename"):
        raise SimnavError("renderer 'egl': pybullet's eglRenderer module is not installed; use renderer 'tiny'")
    plugin = p.loadPlugin(loader.get_filename(), "_eglRendererPlugin", physicsClientId=client)
    if plugin < 0:
        raise SimnavError("renderer 'egl': the EGL renderer plugin failed to load (no EGL driver?); "
                          "use renderer 'tiny'")
    log.info("loaded the EGL renderer plugin (id %d) into client %d", plugin, client)


def connect(renderer: str = "tiny", gravity_mps2: float = 9.81, physics_rate_hz: int = 240,
            solver_iterations: int = 50) -> int:
    """Open a headless (p.DIRECT) pybullet client set up for simnav.

    Args:
        renderer: "tiny" (CPU TinyRenderer, the default) or "egl" (loads the EGL plugin for hardware OpenGL).
            With the plugin loaded every getCameraImage in this client uses it, whatever renderer flag it gets.
            "auto" is not accepted here: resolve it first (`resolve_renderer`) so the caller knows, and records,
            which renderer the client has.
        gravity_mps2: gravity magnitude along -z (m/s^2).
        physics_rate_hz: physics steps per simulated second; the timestep is 1 / rate.
        solver_iterations: constraint solver iterations per step.

    Returns:
        The pybullet client id.

    Raises:
        SimnavError: for an unknown renderer, a non-positive rate, or when the EGL plugin cannot be loaded.
    """
    renderer_flag(renderer)
    if physics_rate_hz <= 0:
        raise SimnavError(f"physics_rate_hz must be positive, got {physics_rate_hz}")
    client = p.connect(p.DIRECT)
    if client < 0:
        raise SimnavError("could not open a pybullet DIRECT client")
    try:
        if renderer == "egl":
            _load_egl(client)
        p.setGravity(0.0, 0.0, -gravity_mps2, physicsClientId=client)
        # Pyramid (two-direction) friction: with the cone model the skid-steer robot's yaw rate depends on its
        # heading in the world and stalls near multiples of 90 degrees. No file caching: pybullet keeps every OBJ
        # it parsed, by file name, for the life of the process (disconnect does not free it), and each world
        # writes its meshes under a fresh temporary name, so the cache never hits and only grows (benchmarks/soak.py).
        p.setPhysicsEngineParameter(fixedTimeStep=1.0 / physics_rate_hz, numSolverIterations=solver_iterations,
                                    numSubSteps=0, enableConeFriction=0, enableFileCaching=0,
                                    physicsClientId=client)
    except BaseException:
        p.disconnect(physicsClientId=client)
        raise
    return client


def disconnect(client: int) -> None:
    """Close a client opened by `connect`; closing one that is already closed is a no-op."""
    if p.isConnected(physicsClientId=client):
        p.disconnect(physicsClientId=client)
