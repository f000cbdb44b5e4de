"""BARN worlds (Benchmark for Autonomous Robot Navigation) from the compact JSON files in worlds/barn/.

Geometry follows the challenge's Gazebo worlds: static cylinders of radius 0.075 m and length 1 m centred at z = 0
(half below the ground), on a 0.15 m lattice; the robot starts in an empty pen at (-2.25, 3) facing +y and the goal
lies 10 m ahead, past the far end of the 4.5 m x 4.5 m obstacle field. The reference path is the challenge's A* path
(start -> path cells -> goal), converted to metres with the challenge's own formula.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from simnav.errors import WorldError
from simnav.resources import worlds_dir
from simnav.sim.world_spec import ObstacleSpec, SurfaceSpec, WorldSpec
from simnav.types import Pose2D

# BARN's Gazebo worlds are flat grey with red cylinders; these keep the hues and add texture so stereo can work.
CYLINDER_SURFACE = SurfaceSpec(pattern="noise", colors=((0.72, 0.25, 0.22), (0.5, 0.16, 0.16), (0.85, 0.55, 0.45)),
                               strength=0.9, scale_m=0.5)
GROUND_SURFACE = SurfaceSpec(pattern="noise", colors=((0.55, 0.55, 0.53), (0.38, 0.38, 0.37), (0.62, 0.6, 0.55)),
                             strength=0.8, scale_m=2.0)
N_WORLDS = 300
# The challenge's run.py: x = 0.15*row - 4.575, y = 0.15*col + 5.075.
_CELL_M, _ROW_X0_M, _COL_Y0_M = 0.15, -4.575, 5.075
_REQUIRED = ("cylinder_radius_m", "cylinder_length_m", "cylinder_centres_xyz_m", "start_xy_yaw", "goal_xy",
             "goal_tolerance_m", "timeout_s")


def barn_path(index: int) -> Path:
    """The shipped JSON file of BARN world `index`.

    Raises:
        WorldError: the index is outside 0..299, or it is a challenge test index (a multiple of 6, not shipped).
    """
    if not 0 <= index < N_WORLDS:
        raise WorldError(f"barn:{index}: BARN indices are 0..{N_WORLDS - 1} (multiples of 6 are test worlds and "
                         "are not shipped)")
    path = worlds_dir() / "barn" / f"world_{index:03d}.json"
    if not path.is_file():
        hint = " (multiples of 6 are the challenge's test worlds and are not shipped)" if index % 6 == 0 else ""
        raise WorldError(f"barn:{index}: no file {path}{hint}; shipped indices are 1..299 except multiples of 6")
    return path


def load_barn_world(index: int) -> WorldSpec:
    """The WorldSpec of shipped BARN world `index` (see `barn_path` for the valid indices)."""
    return load_barn_file(barn_path(index))


def load_barn_file(path: Path | str) -> WorldSpec:
    """Read a world in the BARN JSON format (worlds/barn/README.md).

    Raises:
        WorldError: the file is missing, not JSON, or lacks a required key.
    """
    path = Path(path)
    if not path.is_file():
        raise WorldError(f"BARN world file {path} not found")
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise WorldError(f"BARN world file {path}: not UTF-8 text; save it as UTF-8") from None
    except json.JSONDecodeError as exc:
        raise WorldError(f"BARN world file {path}: malformed JSON at line {exc.lineno}; fix the syntax") from None
    if not isinstance(data, dict):
        raise WorldError(f"BARN world file {path}: expected a JSON object at the top level")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise WorldError(f"BARN world file {path}: missing key {missing[0]!r} (needs {', '.join(_REQUIRED)})")
    try:
        return _spec_from_json(data, path)
    except (TypeError, ValueError, IndexError) as exc:
        raise WorldError(f"BARN world file {path}: bad value ({exc})") from None


def _spec_from_json(data: dict[str, Any], path: Path) -> WorldSpec:
    radius, length = float(data["cylinder_radius_m"]), float(data["cylinder_length_m"])
    centres = [tuple(float(v) for v in c) for c in data["cylinder_centres_xyz_m"]]
    obstacles = tuple(ObstacleSpec(name=f"cylinder_{i}", shape="cylinder", position_m=c, surface=CYLINDER_SURFACE,
                                   radius_m=radius, height_m=length) for i, c in enumerate(centres))
    x0, y0, yaw = (float(v) for v in data["start_xy_yaw"])
    gx, gy = (float(v) for v in data["goal_xy"])
    reference = None
    cells = data.get("path_cells_row_col")
    if cells:
        formula = str(data.get("path_cell_to_xy", "x = 0.15*row - 4.575, y = 0.15*col + 5.075"))
        if "0.15*row - 4.575" not in formula or "0.15*col + 5.075" not in formula:
            raise WorldError(f"BARN world file {path}: unsupported path_cell_to_xy {formula!r}; expected the "
                             "challenge's 'x = 0.15*row - 4.575, y = 0.15*col + 5.075'")
        path_xy = [(_CELL_M * r + _ROW_X0_M, _CELL_M * c + _COL_Y0_M) for r, c in cells]
        reference = tuple([(x0, y0), *path_xy, (gx, gy)])
    xs = [c[0] for c in centres] + [x0, gx]
    ys = [c[1] for c in centres] + [y0, gy]
    # Navigable area: the arena between its side walls, from the pen's back wall to just past the goal.
    bounds = (min(xs) - radius, min(ys) - radius, max(xs) + radius, max(ys) + 1.0)
    index = data.get("index")
    name = f"barn_{int(index):03d}" if index is not None else path.stem
    return WorldSpec(name=name, obstacles=obstacles, ground=GROUND_SURFACE, start=Pose2D(x0, y0, yaw),
                     goal_xy=(gx, gy), goal_tolerance_m=float(data["goal_tolerance_m"]),
                     timeout_s=float(data["timeout_s"]), bounds_xy=bounds, reference_path_xy=reference)


def optimal_time_s(spec: WorldSpec, speed_mps: float = 2.0) -> float:
    """The challenge's optimal time: reference path length / 2 m/s (nan without a reference path)."""
    length = spec.reference_path_length_m()
    return math.nan if length is None else length / speed_mps
