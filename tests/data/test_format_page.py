"""docs/dataset-format.md is enough to read a dataset: a reader written from that page alone reads a generated one.

The reader below uses numpy, PIL, json and hashlib only (no simnav import anywhere in this file): the dataset is
made by the real command line in a subprocess. It checks the checksums and lists, disparity against f*b/depth,
the pyramid's max-pooling, and the voxel labels against the back-projection of the stored depth.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]

# ---------------------------------------------------------------------------------------------------------------
# The reader, from docs/dataset-format.md
# ---------------------------------------------------------------------------------------------------------------


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_manifest(root: Path) -> list[dict]:
    return [json.loads(line) for line in (root / "manifest.jsonl").read_text().splitlines() if line.strip()]


def read_list(root: Path, split: str) -> list[tuple[str, str, str]]:
    return [tuple(line.split()) for line in (root / f"{split}.txt").read_text().splitlines() if line.strip()]


def read_rgb(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


def read_u16(path: Path) -> np.ndarray:
    image = Image.open(path)
    assert image.mode.startswith("I;16") or image.mode == "I", image.mode
    return np.asarray(image).astype(np.uint16)


def read_disparity_px(path: Path) -> np.ndarray:
    """Disparity (px), NaN where invalid (stored 0)."""
    raw = read_u16(path).astype(np.float64)
    return np.where(raw > 0, raw / 256.0, np.nan)


def read_depth_m(path: Path) -> np.ndarray:
    """Z-depth (m), NaN where invalid (stored 0)."""
    raw = read_u16(path).astype(np.float64)
    return np.where(raw > 0, raw / 1000.0, np.nan)


def read_pyramid(path: Path, levels: list[int], prefix: str = "visible") -> dict[int, np.ndarray]:
    with np.load(path, allow_pickle=False) as npz:
        return {g: np.unpackbits(npz[f"{prefix}_{g}"], count=g**3).reshape(g, g, g).astype(bool) for g in levels}


def backprojected_voxels(depth_m: np.ndarray, K: np.ndarray, roi_min: np.ndarray, size_m: float, n: int) -> np.ndarray:
    """The finest grid of voxels holding a back-projected valid depth pixel (camera frame, [ix, iy, iz])."""
    v, u = np.nonzero(np.isfinite(depth_m))
    z = depth_m[v, u]
    points = np.stack([(u - K[0][2]) * z / K[0][0], (v - K[1][2]) * z / K[1][1], z], axis=1)
    index = np.floor((points - roi_min) / size_m).astype(int)
    index = index[np.all((index >= 0) & (index < n), axis=1)]
    grid = np.zeros((n, n, n), bool)
    grid[index[:, 0], index[:, 1], index[:, 2]] = True
    return grid


def max_pool(grid: np.ndarray, factor: int) -> np.ndarray:
    c = grid.shape[0] // factor
    return grid.reshape(c, factor, c, factor, c, factor).any(axis=(1, 3, 5))


# ---------------------------------------------------------------------------------------------------------------
# The test
# ---------------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("format") / "tiny"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, "-m", "simnav", "gen-data", "--config", str(ROOT / "configs/data/tiny.yaml"),
                    "--out", str(root), "--no-progress"], cwd=ROOT, env=env, check=True, capture_output=True)
    return root


def test_checksums_lists_and_manifest_agree(dataset: Path) -> None:
    info = json.loads((dataset / "dataset.json").read_text())
    assert info["format"] == "simnav-stereo/1" and info["complete"] is True
    assert set(info["files"]) == {"manifest.jsonl", "train.txt", "val.txt", "test.txt", "calib.json", "config.yaml"}
    for name, digest in info["files"].items():
        assert sha256(dataset / name) == digest, name
    records = read_manifest(dataset)
    assert [r["index"] for r in records] == list(range(info["num_samples"]))
    for r in records:
        assert r["id"] == f"{r['index']:06d}"
        assert set(r["files"]) == {f"{k}/{r['id']}.{'npz' if k == 'occupancy' else 'png'}"
                                   for k in ("left", "right", "disparity", "depth", "occupancy")}
        for rel, digest in r["files"].items():
            assert sha256(dataset / rel) == digest, rel
    for split in ("train", "val", "test"):
        ids = [r["id"] for r in records if r["split"] == split]
        assert read_list(dataset, split) == [(f"left/{i}.png", f"right/{i}.png", f"disparity/{i}.png") for i in ids]
        assert info["splits"][split] == len(ids)
        assert sorted({r["world"] for r in records if r["split"] == split}) == info["worlds"][split]


def test_images_disparity_depth_and_voxels_follow_the_page(dataset: Path) -> None:
    calib = json.loads((dataset / "calib.json").read_text())
    cam, roi = calib["camera"], calib["roi"]
    K = np.array(calib["K"])
    assert K.tolist() == [[cam["fx_px"], 0, cam["cx_px"]], [0, cam["fy_px"], cam["cy_px"]], [0, 0, 1]]
    w, h = calib["image_size_px"]
    assert (w, h) == (cam["width_px"], cam["height_px"]) and calib["baseline_m"] == cam["baseline_m"]
    fb = cam["fx_px"] * cam["baseline_m"]
    n, size, roi_min = roi["n_voxels"], roi["voxel_size_m"], np.array(roi["min_m"])
    assert roi["levels"] == [n // 8, n // 4, n // 2, n] and roi["index_order"] == "[ix, iy, iz]"
    assert np.allclose(roi["max_m"], roi_min + n * size)
    agree = total = 0
    for r in read_manifest(dataset):
        sid = r["id"]
        left, right = read_rgb(dataset / f"left/{sid}.png"), read_rgb(dataset / f"right/{sid}.png")
        assert left.shape == right.shape == (h, w, 3) and left.dtype == np.uint8
        disparity = read_disparity_px(dataset / f"disparity/{sid}.png")
        depth = read_depth_m(dataset / f"depth/{sid}.png")
        assert disparity.shape == depth.shape == (h, w)
        valid = np.isfinite(depth)
        assert np.array_equal(valid, np.isfinite(disparity))  # fx b / 256 is nearer than the near plane here
        assert valid.any() and np.nanmax(depth) < 0.999 * cam["far_m"]
        z = depth[valid]
        tolerance = 1 / 512 + fb * 0.0005 / z**2 + 1e-9
        assert np.all(np.abs(disparity[valid] - fb / z) <= tolerance)

        npz_path = dataset / f"occupancy/{sid}.npz"
        with np.load(npz_path, allow_pickle=False) as npz:
            assert np.allclose(npz["roi_min_m"], roi_min) and float(npz["voxel_size_m"]) == size
            assert sorted(npz.files) == sorted([*roi["arrays"], "roi_min_m", "voxel_size_m"])
        pyramid = read_pyramid(npz_path, roi["levels"])
        finest = pyramid[n]
        for g in roi["levels"][:-1]:
            assert np.array_equal(pyramid[g], max_pool(finest, n // g))
        assert [int(pyramid[g].sum()) for g in roi["levels"]] == r["meta"]["occupied_voxels"]
        # The labels come from the float depth; the stored millimetres move a point by at most 0.5 mm, so every
        # label is reproduced by the stored depth nudged by up to 0.5 mm, and nearly all by the stored depth itself.
        near = [backprojected_voxels(depth + dz, K, roi_min, size, n) for dz in (-0.0005, 0.0, 0.0005)]
        assert np.all(finest <= (near[0] | near[1] | near[2]))
        assert np.all((near[0] & near[1] & near[2]) <= finest)
        agree += int((near[1] == finest).all())
        total += 1
    assert agree >= total - 1
