"""The right eye rendered in a second process, in parallel with the left: a stereo pair in about one eye's time.

TinyRenderer runs on one core and holds Python's global interpreter lock for the whole `getCameraImage` call, so
two threads render no faster than one. A second process, though, can hold its own copy of the world: it builds
the same world from the same spec and seed (so the same meshes and textures, bit for bit), and before every render
the moving bodies (the robot) are copied into it, base pose and joint positions. The pair then costs about one
eye's time plus about a millisecond of transfer, on a machine with a core to spare; a sweep that already runs one
trial per core gains nothing from it.

What the copy follows: the moving bodies named at construction and the lighting sent with each request. Textures
re-drawn after construction (`BuiltWorld.randomize_appearance`) are not followed, so a caller that re-draws them
must render both eyes in its own process.

Frames: the requested pose is the right eye's OpenCV optical frame in the world (4x4, metres). The reply is the raw
renderer output: RGBA (H, W, 4) uint8 and the non-linear depth buffer (H, W) float32, rows top first.
"""

from __future__ import annotations

import logging
import subprocess
import sys
from collections.abc import Sequence
from multiprocessing import Pipe
from multiprocessing.connection import Connection

import numpy as np
import pybullet as p

from simnav.errors import SimnavError
from simnav.types import Lighting, Pose2D

log = logging.getLogger(__name__)

# The copy is a fresh interpreter (`python -m simnav.sim.eye_process FD`) that talks over one end of a pipe: a fork
# of a process with pybullet clients and torch threads is not safe, and multiprocessing's "spawn" would re-run the
# caller's main script. It costs about a second at start.
_EXITED = "camera.parallel_eyes: the right-eye process exited; set camera.parallel_eyes false"
#: Seconds to wait for the copy to build its world.
START_TIMEOUT_S = 120.0


def moving_state(client: int, body_ids: Sequence[int]) -> list[tuple]:
    """(base position, base orientation, joint positions) of each body: what the copy needs to draw it."""
    state = []
    for body in body_ids:
        position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
        n = p.getNumJoints(body, physicsClientId=client)
        joints = tuple(s[0] for s in p.getJointStates(body, range(n), physicsClientId=client)) if n else ()
        state.append((position, orientation, joints))
    return state


def _apply_state(client: int, body_ids: Sequence[int], state: list[tuple]) -> None:
    for body, (position, orientation, joints) in zip(body_ids, state, strict=True):
        p.resetBasePositionAndOrientation(body, position, orientation, physicsClientId=client)
        for j, angle in enumerate(joints):
            p.resetJointState(body, j, angle, physicsClientId=client)


def _serve(conn: Connection) -> None:
    """The copy's main loop: build the scene, then render the right eye for every request until told to stop."""
    # Imported here: the scene module imports this one.
    from simnav.config import replace
    from simnav.sim.scene import open_scene

    try:
        world, cfg, pose = conn.recv()
        scene = open_scene(world, replace(cfg, camera={"parallel_eyes": False}), pose)
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises it as a SimnavError
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", scene.robot.body_id))
    rig = scene.rig
    moving = [scene.robot.body_id]
    h, w = rig.camera.height_px, rig.camera.width_px
    try:
        while True:
            request = conn.recv()
            if request is None:
                break
            world_T_right, state, lighting = request
            try:
                _apply_state(scene.client, moving, state)
                rig.set_lighting(lighting)
                with rig.culled([world_T_right]):
                    raw = rig.raw_image(world_T_right, segmentation=False)
            except Exception as exc:  # noqa: BLE001 - the parent raises it as one line
                conn.send(("error", f"{type(exc).__name__}: {exc}"))
                continue
            conn.send(("image", h, w))
            # Flat byte views: send_bytes slices a buffer along its first axis.
            conn.send_bytes(np.ascontiguousarray(raw.rgba).reshape(-1).view(np.uint8).data)
            conn.send_bytes(np.ascontiguousarray(raw.depth_buffer).reshape(-1).view(np.uint8).data)
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        scene.close()


class RightEyeProcess:
    """A second process with a copy of the world that renders the right eye on request.

    Args:
        world: the world source or WorldSpec the parent's scene was built from.
        cfg: the parent's resolved configuration (same seed, world and camera settings).
        pose: the pose the parent's robot was placed at (the copy places its robot there too).
        client: the parent's pybullet client.
        robot_body: the parent's robot, the one body that moves, copied before every render; the copy builds its
            robot under the same id (it is built the same way), which is checked at start.

    Raises:
        SimnavError: when the copy cannot start or build its world.
    """

    def __init__(self, world: object, cfg: object, pose: Pose2D | None, client: int, robot_body: int) -> None:
        self._client = client
        self._moving = [robot_body]
        self._conn, child = Pipe(duplex=True)
        self._process: subprocess.Popen | None = subprocess.Popen(
            [sys.executable, "-m", "simnav.sim.eye_process", str(child.fileno())], pass_fds=[child.fileno()],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        child.close()
        self._pending = False
        self._conn.send((world, cfg, pose))
        if not self._conn.poll(START_TIMEOUT_S):
            self.close()
            raise SimnavError(f"camera.parallel_eyes: the right-eye process did not start within "
                              f"{START_TIMEOUT_S:g} s; set camera.parallel_eyes false")
        reply = self._receive_message()
        if reply[0] != "ready":
            self.close()
            raise SimnavError(f"camera.parallel_eyes: the right-eye process could not build the world ({reply[1]}); "
                              "set camera.parallel_eyes false")
        if reply[1] != self._moving[0]:
            self.close()
            raise SimnavError("camera.parallel_eyes: the right-eye process built its robot under another body id; "
                              "set camera.parallel_eyes false")

    def _receive_message(self) -> tuple:
        try:
            return self._conn.recv()
        except (EOFError, OSError) as exc:
            raise SimnavError(_EXITED) from exc

    def request(self, world_T_right: np.ndarray, lighting: Lighting) -> None:
        """Start rendering the right eye at `world_T_right` (4, 4) with the parent's current moving-body state."""
        if self._pending:
            raise SimnavError("RightEyeProcess.request: the previous image was not received yet")
        try:
            self._conn.send((np.asarray(world_T_right, dtype=np.float64), moving_state(self._client, self._moving),
                             lighting))
        except OSError as exc:
            raise SimnavError(_EXITED) from exc
        self._pending = True

    def receive(self) -> tuple[np.ndarray, np.ndarray]:
        """The requested image: RGBA (H, W, 4) uint8 and the depth buffer (H, W) float32."""
        if not self._pending:
            raise SimnavError("RightEyeProcess.receive: nothing was requested")
        self._pending = False
        reply = self._receive_message()
        if reply[0] != "image":
            raise SimnavError(f"camera.parallel_eyes: the right-eye render failed: {reply[1]}")
        _, h, w = reply
        try:
            rgba = np.frombuffer(self._conn.recv_bytes(), dtype=np.uint8).reshape(h, w, 4)
            depth = np.frombuffer(self._conn.recv_bytes(), dtype=np.float32).reshape(h, w)
        except (EOFError, OSError) as exc:
            raise SimnavError(_EXITED) from exc
        return rgba, depth

    def close(self) -> None:
        """Stop the process (idempotent)."""
        if self._process is None:
            return
        try:
            self._conn.send(None)
        except (OSError, ValueError):
            pass
        try:
            self._process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait(timeout=5.0)
        self._conn.close()
        self._process = None


if __name__ == "__main__":
    _serve(Connection(int(sys.argv[1])))
