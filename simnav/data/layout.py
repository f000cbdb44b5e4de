"""The on-disk layout of a simnav stereo dataset (DrivingStereo / KITTI-like) and its file codecs.

```
DIR/
  left/<id>.png        left RGB, uint8 (H, W, 3)
  right/<id>.png       right RGB, uint8 (H, W, 3), the left eye moved baseline_m along camera +x
  disparity/<id>.png   uint16 (H, W): left disparity (px) x 256, 0 = invalid (nothing hit, or d >= 256 px)
  depth/<id>.png       uint16 (H, W): left z-depth in millimetres, 0 = invalid (nothing hit, or z >= 65.535 m)
  occupancy/<id>.npz   the visible-occupancy pyramid (optionally also geometry), packed bits, see below
  calib.json           intrinsics, baseline, ROI, renderer, sensor and jitter settings, encodings
  config.yaml          the resolved SimnavConfig the dataset was made with
  manifest.jsonl       one JSON line per completed sample: world, split, pose, draws, sha256 of each file
  dataset.json         format, config fingerprint, sample count, completeness, sha256 of calib/config/lists
  train.txt val.txt test.txt   `left/<id>.png right/<id>.png disparity/<id>.png` per line (DrivingStereo style)
```

Sample ids are the zero-padded global sample index (`000123`). The occupancy npz holds, per level g in
(n/8, n/4, n/2, n): `visible_<g>` = `np.packbits(grid.ravel())` of the (g, g, g) bool grid indexed [ix, iy, iz]
in C order (camera optical frame: x right, y down, z forward; bounds in calib.json, convention of
simnav.voxels), plus `roi_min_m` (3,) and `voxel_size_m`. The npz is written with a fixed zip timestamp so
the same sample always has the same bytes (and sha256).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from simnav.errors import SimnavError
from simnav.io import atomic_write_bytes

FORMAT = "simnav-stereo/1"
SAMPLE_DIRS = ("left", "right", "disparity", "depth", "occupancy")
SPLITS = ("train", "val", "test")
DISPARITY_SCALE = 256.0
DEPTH_SCALE_PER_M = 1000.0
MANIFEST = "manifest.jsonl"
DATASET_INFO = "dataset.json"
CALIB = "calib.json"
CONFIG = "config.yaml"
# A fixed zip member timestamp (the zip epoch) keeps npz bytes reproducible: numpy's savez stamps the wall clock.
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


class DatasetError(SimnavError):
    """A dataset folder is missing, incomplete, corrupted, or belongs to another config."""


def sample_id(index: int) -> str:
    """The id of sample `index` (zero-padded to 6 digits, wider when needed)."""
    return f"{index:06d}"


def sample_paths(sid: str) -> dict[str, str]:
    """Relative paths of one sample's files, keyed by kind (left, right, disparity, depth, occupancy)."""
    return {kind: f"{kind}/{sid}.{'npz' if kind == 'occupancy' else 'png'}" for kind in SAMPLE_DIRS}


def sha256_bytes(data: bytes) -> str:
    """Hex sha256 of `data`."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    """Hex sha256 of a file's contents."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------------------------
# Codecs
# ---------------------------------------------------------------------------------------------------------------


def encode_rgb_png(rgb: np.ndarray, compression: int = 3) -> bytes:
    """(H, W, 3) uint8 RGB -> PNG bytes."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, compression])
    if not ok:
        raise DatasetError("PNG encoding of an RGB image failed")
    return buf.tobytes()


def encode_u16_png(values: np.ndarray, compression: int = 3) -> bytes:
    """(H, W) uint16 -> 16-bit grey PNG bytes."""
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(values, dtype=np.uint16),
                           [cv2.IMWRITE_PNG_COMPRESSION, compression])
    if not ok:
        raise DatasetError("PNG encoding of a 16-bit image failed")
    return buf.tobytes()


def depth_to_png_values(depth_m: np.ndarray, max_valid_m: float) -> np.ndarray:
    """Metric z-depth (m) -> uint16 millimetres; 0 where invalid (<= 0, non-finite, >= `max_valid_m`, > 65.535 m)."""
    depth = np.asarray(depth_m, dtype=np.float32)
    valid = np.isfinite(depth) & (depth > 0) & (depth < max_valid_m)
    mm = np.rint(np.where(valid, depth, 0.0) * DEPTH_SCALE_PER_M)
    mm[mm > np.iinfo(np.uint16).max] = 0
    return mm.astype(np.uint16)


def disparity_to_png_values(depth_m: np.ndarray, fx_px: float, baseline_m: float, max_valid_m: float) -> np.ndarray:
    """Metric z-depth (m) -> uint16 disparity x 256 (d = fx b / z); 0 where invalid or d >= 256 px.

    The disparity comes from the float depth, not from the rounded millimetres, so it is as exact as the
    encoding allows (1/256 px). Points nearer than fx b / 256 (8.8 cm at fx 188 px, b 0.12 m) cannot be
    encoded and are marked invalid.
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    valid = np.isfinite(depth) & (depth > 0) & (depth < max_valid_m)
    disparity = np.zeros_like(depth)
    np.divide(fx_px * baseline_m, depth, out=disparity, where=valid)
    scaled = np.rint(disparity * DISPARITY_SCALE)
    scaled[scaled > np.iinfo(np.uint16).max] = 0
    return scaled.astype(np.uint16)


def read_png(path: Path, kind: str) -> np.ndarray:
    """Read one PNG of the layout: "rgb" -> (H, W, 3) uint8 RGB, "u16" -> (H, W) uint16.

    Raises:
        DatasetError: naming the file when it is missing, unreadable or of the wrong type.
    """
    if not path.is_file():
        raise DatasetError(f"{path}: missing")
    data = np.fromfile(path, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise DatasetError(f"{path}: not a readable PNG (corrupted or truncated)")
    if kind == "rgb":
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
            raise DatasetError(f"{path}: expected an 8-bit RGB image, got {img.dtype} {img.shape}")
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)
    if img.dtype != np.uint16 or img.ndim != 2:
        raise DatasetError(f"{path}: expected a 16-bit single-channel PNG, got {img.dtype} {img.shape}")
    return img


def encode_pyramid_npz(levels: Mapping[str, Iterable[np.ndarray]], roi_min_m: np.ndarray,
                       voxel_size_m: float) -> bytes:
    """Pack occupancy pyramids into reproducible npz bytes.

    Args:
        levels: prefix ("visible", "geometry") -> grids coarse to fine, each (g, g, g), occupied where >= 0.5.
        roi_min_m: (3,) lower ROI corner in the camera frame (m).
        voxel_size_m: finest voxel edge (m).
    """
    arrays: dict[str, np.ndarray] = {}
    for prefix, grids in levels.items():
        for grid in grids:
            arrays[f"{prefix}_{grid.shape[0]}"] = np.packbits(np.asarray(grid) >= 0.5)
    arrays["roi_min_m"] = np.asarray(roi_min_m, dtype=np.float64)
    arrays["voxel_size_m"] = np.float64(voxel_size_m)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, array in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, member.getvalue())
    return buffer.getvalue()


def read_pyramid_npz(path: Path, n_voxels: int, prefix: str = "visible") -> tuple[np.ndarray, ...]:
    """Unpack the (g, g, g) bool grids of one pyramid, coarse to fine, from an occupancy npz.

    Raises:
        DatasetError: naming the file when it is missing, corrupted or lacks a level.
    """
    if not path.is_file():
        raise DatasetError(f"{path}: missing")
    sizes = [n_voxels >> k for k in (3, 2, 1, 0)]
    try:
        with np.load(path, allow_pickle=False) as npz:
            packed = {g: npz[f"{prefix}_{g}"] for g in sizes}
    except KeyError as exc:
        raise DatasetError(f"{path}: no array {exc} (made for another ROI size than {n_voxels}^3?)") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise DatasetError(f"{path}: not a readable occupancy npz ({exc.__class__.__name__}: corrupted?)") from None
    grids = []
    for g in sizes:
        if packed[g].size * 8 < g**3:
            raise DatasetError(f"{path}: {prefix}_{g} holds {packed[g].size} bytes, expected {g**3 // 8}")
        grids.append(np.unpackbits(packed[g], count=g**3).astype(bool).reshape(g, g, g))
    return tuple(grids)


# ---------------------------------------------------------------------------------------------------------------
# Manifest and dataset info
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SampleRecord:
    """One completed sample as the manifest stores it.

    Attributes:
        index: global sample index (its id is `sample_id(index)`).
        world: the world source string the sample was rendered in.
        split: "train", "val" or "test".
        files: relative path -> sha256 of every file of the sample.
        meta: the sample's draws (pose, camera jitter, lighting, sensor settings, voxel counts); JSON data.
    """

    index: int
    world: str
    split: str
    files: dict[str, str]
    meta: dict[str, Any]

    @property
    def id(self) -> str:
        """The sample id."""
        return sample_id(self.index)

    def to_json(self) -> str:
        """One manifest line (no newline), keys in a fixed order so equal samples give equal lines."""
        return json.dumps({"id": self.id, "index": self.index, "world": self.world, "split": self.split,
                           "files": self.files, "meta": self.meta}, sort_keys=True, separators=(",", ":"))

    @classmethod
    def from_json(cls, line: str) -> SampleRecord:
        """Parse one manifest line (raises ValueError / KeyError / TypeError when malformed)."""
        d = json.loads(line)
        record = cls(index=int(d["index"]), world=str(d["world"]), split=str(d["split"]),
                     files={str(k): str(v) for k, v in d["files"].items()}, meta=dict(d["meta"]))
        if record.split not in SPLITS or d["id"] != record.id:
            raise ValueError("bad split or id")
        return record


def read_manifest(root: Path, truncated_tail: str = "error") -> dict[int, SampleRecord]:
    """The samples recorded in `root/manifest.jsonl`, by index.

    A generation killed while appending can leave a truncated last line. `truncated_tail` says what to do with
    it: "error", "ignore" (e.g. reading a dataset that is still being written) or "repair" (drop it from the
    file; its sample is regenerated).

    Raises:
        DatasetError: a malformed line (other than a truncated last one being ignored or repaired).
    """
    if truncated_tail not in ("error", "ignore", "repair"):
        raise ValueError(f"truncated_tail must be error, ignore or repair, got {truncated_tail!r}")
    path = root / MANIFEST
    if not path.is_file():
        return {}
    text = path.read_text()
    lines = text.split("\n")
    records: dict[int, SampleRecord] = {}
    good_chars = 0
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            good_chars += len(line) + 1
            continue
        try:
            record = SampleRecord.from_json(line)
        except (ValueError, KeyError, TypeError, AttributeError):
            last = all(not rest.strip() for rest in lines[number:])
            if last and truncated_tail == "repair":
                atomic_write_bytes(path, text[:good_chars].encode())
                break
            if last and truncated_tail == "ignore":
                break
            raise DatasetError(f"{path}:{number}: malformed manifest line; the dataset is damaged, "
                               "regenerate it into a new folder") from None
        records[record.index] = record
        good_chars += len(line) + 1
    return records


def read_dataset_info(root: Path) -> dict[str, Any]:
    """The parsed `dataset.json` of a dataset folder.

    Raises:
        DatasetError: the folder is not a simnav dataset or the file is unreadable.
    """
    path = root / DATASET_INFO
    if not path.is_file():
        raise DatasetError(f"{root}: not a simnav dataset ({DATASET_INFO} missing); generate one with "
                           "`simnav gen-data --out DIR`")
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: unreadable ({exc.__class__.__name__}); the dataset is damaged") from None
    found = info.get("format") if isinstance(info, dict) else None
    if found != FORMAT:
        raise DatasetError(f"{path}: not a {FORMAT} dataset (format {found!r})")
    return info


def write_json(path: Path, data: Any) -> bytes:
    """Write `data` as indented, key-sorted JSON atomically; returns the bytes written."""
    payload = (json.dumps(data, indent=2, sort_keys=True) + "\n").encode()
    atomic_write_bytes(path, payload)
    return payload


def list_line(sid: str) -> str:
    """One list-file line: the left, right and disparity paths, as DrivingStereo lists them."""
    paths = sample_paths(sid)
    return f"{paths['left']} {paths['right']} {paths['disparity']}"


def read_list_file(path: Path) -> list[tuple[str, ...]]:
    """Rows of a list file: each line split on whitespace (blank lines and `#` comments skipped).

    Raises:
        DatasetError: the file is missing.
    """
    if not path.is_file():
        raise DatasetError(f"{path}: list file missing")
    rows = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            rows.append(tuple(line.split()))
    return rows
