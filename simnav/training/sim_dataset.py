"""A torch Dataset over a simnav stereo dataset folder (layout: simnav.data.layout).

Each item is a dict:
- "id": the sample id (str);
- "left", "right": (3, H, W) float32 tensors, normalised like the network expects
  (`simnav.perception.stereovoxelnet.network.normalize_images`: RGB / 255, ImageNet mean and std);
- "voxel_grid": list of 4 float32 tensors (g, g, g), coarse to fine (n/8 ... n), 0/1, indexed [ix, iy, iz] in the
  left camera optical frame (x right, y down, z forward; ROI in calib.json);
- optionally "disparity" (H, W) float32 px (0 = invalid) and "depth" (H, W) float32 m (0 = invalid).

The default collate batches "left"/"right" to (B, 3, H, W), each level of "voxel_grid" to (B, g, g, g) and "id"
to a list.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from simnav.config import renderer_parity
from simnav.data.layout import (
    CALIB,
    DEPTH_SCALE_PER_M,
    DISPARITY_SCALE,
    SPLITS,
    DatasetError,
    read_dataset_info,
    read_list_file,
    read_manifest,
    read_png,
    read_pyramid_npz,
    sample_paths,
    sha256_file,
)
from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher
from simnav.perception.stereovoxelnet.network import fit_to_input, normalize_images

log = logging.getLogger(__name__)


def calib_renderer(calib: dict[str, Any]) -> tuple[str, str | None]:
    """(renderer, parity contract) that a dataset's calib.json records (simnav.config.renderer_parity).

    Datasets made before the contract carry no `renderer_parity`: TinyRenderer's then count as today's reference
    look, EGL's as raw plugin images (None).
    """
    renderer = str(calib.get("renderer", "tiny"))
    return renderer, renderer_parity(renderer, calib.get("renderer_parity"))


class SimStereoDataset(Dataset):
    """Samples of one split (or all) of a simnav stereo dataset.

    Attributes:
        root: the dataset folder.
        split: "train", "val", "test" or "all".
        ids: sample ids in the order items are served.
        calib: the parsed calib.json.
        renderer: "tiny" or "egl", the renderer that drew the images.
        renderer_parity: the renderer-parity contract they were made under, or None (see `calib_renderer`).
        n_voxels: finest grid size (voxels per side).
        bad_samples: id -> error message of every sample skipped so far (in this process), with on_error="skip".
    """

    def __init__(self, root: Path | str, split: str = "train", on_error: str = "raise", load_depth: bool = False,
                 allow_incomplete: bool = False, input_size: tuple[int, int] | None = None,
                 evidence: EvidenceMatcher | None = None) -> None:
        """Open a dataset folder.

        Args:
            root: the dataset folder.
            split: "train", "val", "test" or "all".
            on_error: "raise" (a DatasetError naming the file) or "skip" (log it, remember it in `bad_samples`
                and serve the next good sample instead).
            load_depth: also return "disparity" and "depth".
            allow_incomplete: read a dataset still being generated (or interrupted) from its manifest; its split
                lists are not written yet.
            input_size: (width, height) px of the network input; images are area-averaged down to it (a
                whole-number fraction of the stored size, see `stereovoxelnet.input_scale`). None: as stored.
            evidence: also return "sgbm_disparity", the (H/k, W/k) float32 SGBM disparity (px) a network with
                `sgbm_evidence` takes (simnav.perception.stereovoxelnet.evidence_matcher), negative where
                invalid. None: not computed.

        Raises:
            DatasetError: not a dataset, incomplete (unless allowed), unknown split, empty split.
        """
        if split not in (*SPLITS, "all"):
            raise DatasetError(f"split {split!r}: choose one of {', '.join(SPLITS)} or all")
        if on_error not in ("raise", "skip"):
            raise DatasetError(f"on_error {on_error!r}: choose raise or skip")
        self.root = Path(root)
        self.split = split
        self.on_error = on_error
        self.load_depth = load_depth
        self.input_size = input_size
        self.evidence = evidence
        info = read_dataset_info(self.root)
        try:
            self.calib: dict[str, Any] = json.loads((self.root / CALIB).read_text())
            self.n_voxels = int(self.calib["roi"]["n_voxels"])
            self.renderer, self.renderer_parity = calib_renderer(self.calib)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise DatasetError(f"{self.root / CALIB}: missing or unreadable ({exc.__class__.__name__})") from None
        splits = SPLITS if split == "all" else (split,)
        if info.get("complete"):
            ids = []
            for s in splits:
                ids += [Path(row[0]).stem for row in read_list_file(self.root / f"{s}.txt")]
        elif allow_incomplete:
            records = read_manifest(self.root, truncated_tail="ignore")
            ids = [records[i].id for i in sorted(records) if records[i].split in splits]
        else:
            recorded = len(read_manifest(self.root, truncated_tail="ignore"))  # what --verify counts
            raise DatasetError(f"{self.root}: incomplete dataset ({recorded} of {info.get('num_samples')} samples); "
                               f"finish it with `simnav gen-data --config {self.root / 'config.yaml'} --out "
                               f"{self.root}`, or read it as it is (`simnav eval --allow-incomplete`, "
                               f"`simnav train --set allow_incomplete=true`)")
        self.ids: list[str] = sorted(ids)
        if not self.ids:
            raise DatasetError(f"{self.root}: the {split} split holds no samples")
        self.bad_samples: dict[str, str] = {}

    def __len__(self) -> int:
        return len(self.ids)

    def load(self, sid: str) -> dict[str, Any]:
        """Read one sample by id (no skipping).

        Raises:
            DatasetError: naming the missing or corrupted file.
        """
        paths = {k: self.root / v for k, v in sample_paths(sid).items()}
        left = read_png(paths["left"], "rgb")
        right = read_png(paths["right"], "rgb")
        if left.shape != right.shape:
            raise DatasetError(f"{paths['right']}: size {right.shape[:2]} differs from the left image's "
                               f"{left.shape[:2]}")
        grids = read_pyramid_npz(paths["occupancy"], self.n_voxels)
        if self.input_size is not None:
            left, right = fit_to_input(left, self.input_size), fit_to_input(right, self.input_size)
        item: dict[str, Any] = {
            "id": sid,
            "left": normalize_images(left)[0],
            "right": normalize_images(right)[0],
            "voxel_grid": [torch.from_numpy(g.astype(np.float32)) for g in grids],
        }
        if self.evidence is not None:
            item["sgbm_disparity"] = torch.from_numpy(self.evidence(left, right))
        if self.load_depth:
            item["disparity"] = torch.from_numpy(read_png(paths["disparity"], "u16").astype(np.float32)
                                                 / DISPARITY_SCALE)
            item["depth"] = torch.from_numpy(read_png(paths["depth"], "u16").astype(np.float32) / DEPTH_SCALE_PER_M)
        return item

    def __getitem__(self, index: int) -> dict[str, Any]:
        if self.on_error == "raise":
            return self.load(self.ids[index])
        for step in range(len(self.ids)):
            sid = self.ids[(index + step) % len(self.ids)]
            if sid in self.bad_samples:
                continue
            try:
                return self.load(sid)
            except DatasetError as exc:
                self.bad_samples[sid] = str(exc)
                log.warning("skipping bad sample %s: %s", sid, exc)
        raise DatasetError(f"{self.root}: every sample of the {self.split} split is bad; first: "
                           f"{next(iter(self.bad_samples.values()))}")

    def check(self, checksums: bool = True) -> dict[str, str]:
        """Check every sample of this split up front; with on_error="skip" drop the bad ones from `ids`.

        Args:
            checksums: compare sha256 against the manifest (else only decode the files).

        Returns:
            id -> error message of every bad sample found (also merged into `bad_samples`).

        Raises:
            DatasetError: the first bad sample, when on_error="raise".
        """
        records = {r.id: r for r in read_manifest(self.root, truncated_tail="ignore").values()} if checksums else {}
        bad: dict[str, str] = {}
        for sid in self.ids:
            try:
                if checksums:
                    record = records.get(sid)
                    if record is None:
                        raise DatasetError(f"{self.root / 'manifest.jsonl'}: no record of sample {sid}")
                    for rel, digest in record.files.items():
                        path = self.root / rel
                        if not path.is_file():
                            raise DatasetError(f"{path}: missing")
                        if sha256_file(path) != digest:
                            raise DatasetError(f"{path}: checksum mismatch (corrupted or modified)")
                else:
                    self.load(sid)
            except DatasetError as exc:
                if self.on_error == "raise":
                    raise
                bad[sid] = str(exc)
        if bad:
            log.warning("%d bad sample(s) in %s (%s split), skipped; first: %s", len(bad), self.root, self.split,
                        next(iter(bad.values())))
            self.bad_samples.update(bad)
            self.ids = [sid for sid in self.ids if sid not in bad]
        return bad
