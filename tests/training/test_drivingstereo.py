"""The DrivingStereo reader on a synthetic miniature DrivingStereo folder."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from simnav.data import DatasetError
from simnav.training.drivingstereo import (
    DrivingStereoCamera,
    DrivingStereoDataset,
    disparity_to_points,
    paper_level_offsets,
    voxelize_maxpool,
    voxelize_paper,
)

CAM = DrivingStereoCamera()
WALL_Z_M = 10.0


def write_frame(root: Path, name: str, width: int, height: int) -> str:
    """A frame seeing a fronto-parallel wall 10 m ahead over its lower half; returns its list line."""
    rng = np.random.default_rng(len(name))
    left = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
    right = np.roll(left, -54, axis=1)
    disparity = np.zeros((height, width), np.uint16)
    disparity[height // 2:, :] = round(CAM.fx_px * CAM.baseline_m / WALL_Z_M * 256)
    paths = (f"train-left-image/{name}.jpg", f"train-right-image/{name}.jpg", f"train-disparity-map/{name}.png")
    for rel, img in zip(paths, (left, right, disparity), strict=True):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(root / rel), img)
    return " ".join(f"./{p}" for p in paths)


@pytest.fixture()
def mini(tmp_path: Path) -> Path:
    lines = [write_frame(tmp_path, "2018-07-09-16-11-56_2018-07-09-16-11-56-502", 881, 400),
             write_frame(tmp_path, "2018-07-09-16-11-56_2018-07-09-16-11-57-102", 700, 400)]
    (tmp_path / "DS_train.txt").write_text("\n".join(lines) + "\n")
    return tmp_path


def test_reader_crops_pads_and_voxelises(mini: Path) -> None:
    data = DrivingStereoDataset(mini, "DS_train.txt")
    assert len(data) == 2
    item = data[0]
    assert item["left"].shape == (3, 400, 880) and item["right"].shape == (3, 400, 880)
    assert item["disparity"].shape == (400, 880) and item["right_pad"] == 0
    assert [tuple(g.shape) for g in item["voxel_grid"]] == [(8, 8, 8), (16, 16, 16), (32, 32, 32), (64, 64, 64)]
    fine = item["voxel_grid"][-1]
    iz = torch.nonzero(fine)[:, 2].unique().tolist()
    assert iz == [int(WALL_Z_M / 0.5)]  # the wall, 10 m ahead, in 0.5 m voxels
    narrow = data[1]
    assert narrow["right_pad"] == 180 and narrow["left"].shape == (3, 400, 880)
    assert torch.all(narrow["left"][:, :, 700:] == 0) and torch.all(narrow["disparity"][:, 700:] == 0)
    assert data.load(0)["id"].endswith("11-56-502.jpg")


def test_back_projection_has_the_baseline_shift() -> None:
    disparity = np.zeros((400, 880), np.float32)
    u, v = 455, 300
    disparity[v, u] = CAM.fx_px * CAM.baseline_m / 8.0
    shifted = disparity_to_points(disparity, CAM)
    plain = disparity_to_points(disparity, CAM, x_shift_m=0.0)
    assert shifted.shape == (1, 3) and shifted[0, 2] == pytest.approx(8.0)
    assert shifted[0, 0] - plain[0, 0] == pytest.approx(0.54)
    assert plain[0, 1] == pytest.approx((v - CAM.cy_px) * 8.0 / CAM.fy_px)


def test_paper_levels_differ_from_maxpool_where_the_paper_says() -> None:
    assert [paper_level_offsets(g) for g in (8, 16, 32, 64)] == [(4, 7, 0), (8, 15, 0), (16, 31, 0), (32, 62, 0)]
    # y = -29.5 m: inside the 32^3/64^3 extent [-31, 1), above the 8^3 extent [-28, 4) of the paper's grids.
    # y = 1.0 m (the inclusive ROI bound) is one index past the 64^3 grid and inside the paper's 8^3 one.
    points = np.array([[0.2, -29.5, 5.2], [0.2, 1.0, 5.2]])
    paper = voxelize_paper(points)
    nested = voxelize_maxpool(points)
    assert np.array_equal(paper[3], nested[3]) and paper[3].sum() == 1
    assert nested[0].sum() == 1 and nested[0][4, 0, 1]
    assert paper[0].sum() == 1 and paper[0][4, 7, 1]  # only the y = 1 m point, in the 8^3 grid's last row
    for coarse, g in zip(nested[:3], (8, 16, 32), strict=True):
        assert coarse.shape == (g, g, g)


def test_bad_frames_are_named_or_skipped(mini: Path) -> None:
    (mini / "train-disparity-map" / "2018-07-09-16-11-56_2018-07-09-16-11-56-502.png").write_bytes(b"\x89PNG")
    with pytest.raises(DatasetError, match="11-56-502.png: not a readable image"):
        DrivingStereoDataset(mini, "DS_train.txt")[0]
    lenient = DrivingStereoDataset(mini, "DS_train.txt", on_error="skip")
    assert lenient[0]["right_pad"] == 180 and len(lenient.bad_samples) == 1
    with pytest.raises(DatasetError, match="list file missing"):
        DrivingStereoDataset(mini, "DS_test.txt")
