"""One row per control tick, streamed to `steps.csv` as the trial runs (so a crash keeps what came before)."""

from __future__ import annotations

import csv
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO


@dataclass(frozen=True)
class StepRecord:
    """What happened in one control tick.

    Poses are in the world frame (m, rad); velocities in the robot frame (m/s, rad/s); times are simulated
    seconds except the `*_ms` fields, which are wall milliseconds on the machine that ran the trial
    (`physics_ms` covers the physics steps since the previous logged tick). `perception_iou` and `near_recall`
    are NaN unless `trial.score_perception` scored the tick (simnav.trials.perception_score).
    """

    tick: int
    time_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    cmd_v_mps: float
    cmd_w_radps: float
    meas_v_mps: float
    meas_w_radps: float
    collisions: int
    contact_bodies: str
    in_contact: bool
    clearance_m: float
    goal_distance_m: float
    level: int
    perception_ms: float
    macs: int
    active_voxels: str
    mapping_ms: float
    planner_ms: float
    render_ms: float
    physics_ms: float
    latency_s: float
    recovery: bool
    perception_iou: float = math.nan
    near_recall: float = math.nan

    @classmethod
    def columns(cls) -> list[str]:
        """CSV header, in field order."""
        return [f.name for f in dataclasses.fields(cls)]


class StepWriter:
    """Appends StepRecords to a CSV file, flushing every row."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file: IO[str] = self.path.open("w", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=StepRecord.columns())
        self._writer.writeheader()

    def write(self, record: StepRecord) -> None:
        """Append one row."""
        row = dataclasses.asdict(record)
        for key, value in row.items():
            if isinstance(value, float):
                row[key] = f"{value:.6g}"
        self._writer.writerow(row)
        self._file.flush()

    def close(self) -> None:
        """Close the file."""
        self._file.close()


def read_steps(path: Path) -> list[dict[str, str]]:
    """Read a steps.csv back as rows of strings."""
    with Path(path).open(newline="") as fh:
        return list(csv.DictReader(fh))
