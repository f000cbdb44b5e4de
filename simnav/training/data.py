"""Training data plumbing: open a dataset for a model preset, check that they fit, and serve seeded batches.

Shuffling is a pure function of (seed, epoch): `EpochBatchSampler` draws one permutation per epoch from its own
generator and can start at any batch, so a resumed run continues with exactly the batches it would have seen.
"""

from __future__ import annotations

import hashlib
import json
import logging
import random
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import ConcatDataset, DataLoader, Dataset, Sampler

from simnav.config import renderer_parity, renderers_agree
from simnav.data.layout import CALIB, DATASET_INFO, DatasetError
from simnav.errors import ConfigError
from simnav.perception.stereovoxelnet import StereoVoxelNetConfig, input_scale
from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher
from simnav.training.sim_dataset import SimStereoDataset, calib_renderer
from simnav.types import CameraModel
from simnav.voxels import VoxelGridSpec

log = logging.getLogger(__name__)


def calib_camera(calib: dict[str, Any]) -> CameraModel:
    """The CameraModel of a dataset's calib.json.

    Raises:
        DatasetError: the calib has no complete camera section.
    """
    try:
        c = calib["camera"]
        return CameraModel(int(c["width_px"]), int(c["height_px"]), float(c["fx_px"]), float(c["fy_px"]),
                           float(c["cx_px"]), float(c["cy_px"]), float(c["baseline_m"]), float(c["near_m"]),
                           float(c["far_m"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetError(f"calib.json: camera section incomplete ({exc.__class__.__name__}: {exc})") from None


def calib_grid(calib: dict[str, Any]) -> VoxelGridSpec:
    """The finest voxel grid (camera optical frame) of a dataset's calib.json.

    Raises:
        DatasetError: the calib has no complete ROI section.
    """
    try:
        roi = calib["roi"]
        lo = [float(v) for v in roi["min_m"]]
        return VoxelGridSpec(int(roi["n_voxels"]), float(roi["voxel_size_m"]), lo[0], lo[1], lo[2])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise DatasetError(f"calib.json: roi section incomplete ({exc.__class__.__name__}: {exc})") from None


def check_dataset_fits(root: Path, calib: dict[str, Any], model: StereoVoxelNetConfig, preset: str) -> None:
    """Refuse a dataset whose images, camera or ROI differ from what the model preset was built for.

    Raises:
        ConfigError: one line naming every differing quantity (dataset vs model).
    """
    camera, grid = calib_camera(calib), calib_grid(calib)
    _, problems = input_scale(model, camera)
    mine = model.grid()
    if grid.n_voxels != mine.n_voxels or not np.allclose(
            [grid.voxel_size_m, *grid.min_m], [mine.voxel_size_m, *mine.min_m], atol=1e-6):
        problems.append(f"ROI {grid.n_voxels}^3 of {grid.voxel_size_m:g} m from {grid.min_m.round(3).tolist()} vs "
                        f"{mine.n_voxels}^3 of {mine.voxel_size_m:g} m from {mine.min_m.round(3).tolist()}")
    if problems:
        raise ConfigError(f"dataset {root} does not fit model preset {preset}: " + "; ".join(problems)
                          + " [dataset vs model]; pick the preset the dataset was made for, or regenerate it")


def open_split(root: Path | str, split: str, on_error: str, allow_incomplete: bool,
               input_size: tuple[int, int] | None = None, load_depth: bool = False,
               evidence: EvidenceMatcher | None = None) -> SimStereoDataset | None:
    """One split of a dataset, or None when that split holds no samples.

    `input_size` (width, height) px: images are area-averaged down to the network input; `load_depth`: items
    also hold "disparity" and "depth"; `evidence`: items also hold "sgbm_disparity" (see SimStereoDataset).

    Raises:
        DatasetError: not a dataset, incomplete (unless allowed), unreadable calib.
    """
    try:
        return SimStereoDataset(root, split=split, on_error=on_error, allow_incomplete=allow_incomplete,
                                input_size=input_size, load_depth=load_depth, evidence=evidence)
    except DatasetError as exc:
        if "holds no samples" in str(exc):
            return None
        raise


def dataset_fingerprint(root: Path | str, ids: list[str]) -> dict[str, Any]:
    """What identifies the training data of a run: the dataset config hash and a hash of the sample ids used.

    Returns:
        {"root", "config_sha256", "num_samples", "ids_sha256"} (JSON data, stored in checkpoints).
    """
    root = Path(root)
    try:
        info = json.loads((root / DATASET_INFO).read_text())
    except (OSError, ValueError):
        info = {}
    try:
        calib = json.loads((root / CALIB).read_text())
    except (OSError, ValueError):
        calib = {}
    renderer, parity = calib_renderer(calib)
    return {"root": str(root.resolve()), "config_sha256": str(info.get("config_sha256", "")),
            "num_samples": len(ids), "ids_sha256": hashlib.sha256("\n".join(ids).encode()).hexdigest(),
            "renderer": renderer, "renderer_parity": parity}


def trained_renderers(extra: dict[str, Any]) -> list[tuple[str, str | None]]:
    """(renderer, parity) of each dataset a checkpoint was trained on, from its metadata; [] when unrecorded.

    Checkpoints exported before the renderer was recorded say nothing; their datasets were all TinyRenderer's.
    """
    dataset = extra.get("dataset") or {}
    parts = dataset.get("datasets", [dataset]) if isinstance(dataset, dict) else []
    return [(str(part["renderer"]), renderer_parity(str(part["renderer"]), part.get("renderer_parity")))
            for part in parts if isinstance(part, dict) and "renderer" in part]


def renderer_warning(extra: dict[str, Any], calib: dict[str, Any], checkpoint: Path | str, root: Path | str) -> str:
    """A warning when a checkpoint trained on one renderer meets a dataset of the other without parity; else "".

    Parity (simnav.config.renderers_agree) holds when both sides were made under today's RENDER_PARITY contract.
    """
    renderer, parity = calib_renderer(calib)
    trained = trained_renderers(extra) or [("tiny", renderer_parity("tiny"))]
    others = sorted({f"{r} ({p or 'no parity contract'})" for r, p in trained
                     if not renderers_agree(r, p, renderer, parity)})
    if not others:
        return ""
    return (f"checkpoint {checkpoint} was trained on images of renderer {', '.join(others)}; dataset {root} was "
            f"drawn by {renderer} ({parity or 'no parity contract'}): the two renderers' images are not known to "
            f"agree (docs/results/renderers.md), so scores may reflect the renderer as much as the network")


def datasets_fingerprint(roots: Sequence[Path | str], ids: Sequence[list[str]]) -> dict[str, Any]:
    """The training data of a run drawn from one or several datasets (`ids[k]`: the samples used of `roots[k]`).

    One dataset: its `dataset_fingerprint`. Several: {"datasets": [each one's fingerprint], "num_samples": total,
    "ids_sha256": a hash over the parts' hashes in order}, so the resume check sees any change of part or order.
    """
    parts = [dataset_fingerprint(root, part_ids) for root, part_ids in zip(roots, ids, strict=True)]
    if len(parts) == 1:
        return parts[0]
    first = parts[0]
    for part in parts[1:]:
        if not renderers_agree(first["renderer"], first["renderer_parity"], part["renderer"],
                               part["renderer_parity"]):
            log.warning("training on datasets of two renderers without parity: %s (%s) and %s (%s)",
                        first["root"], first["renderer"], part["root"], part["renderer"])
    joined = "\n".join(part["ids_sha256"] for part in parts)
    return {"datasets": parts, "num_samples": sum(part["num_samples"] for part in parts),
            "ids_sha256": hashlib.sha256(joined.encode()).hexdigest()}


class JoinedDataset(ConcatDataset):
    """One split of several datasets served as one, in the order given (training on several datasets at once).

    Items are the parts' items, unchanged. Attributes: `parts` (the datasets), `ids` ("K:ID", K = the part's
    position, so an id names one sample across parts) and `calib` (the first part's calib.json, when the parts
    have one; every part was checked to fit the same model preset).
    """

    def __init__(self, parts: Sequence[Dataset]) -> None:
        super().__init__(list(parts))
        self.parts: list[Dataset] = list(parts)
        self.ids: list[str] = [f"{k}:{sample}" for k, part in enumerate(self.parts) for sample in part.ids]
        self.calib: dict[str, Any] | None = getattr(self.parts[0], "calib", None)


def join_parts(parts: Sequence[Dataset]) -> Dataset:
    """The one dataset of a list of parts: the part itself when there is one (no wrapper), else a JoinedDataset."""
    return parts[0] if len(parts) == 1 else JoinedDataset(parts)


class EpochBatchSampler(Sampler[list[int]]):
    """Batches of one epoch: a seeded permutation of the indices cut into full batches (the remainder dropped).

    Args:
        num_items: dataset length.
        batch_size: samples per batch.
        seed: run seed.
        epoch: epoch number (0-based); each epoch has its own permutation.
        start_batch: first batch to serve (resuming mid-epoch).
        shuffle: False serves the indices in order.
    """

    def __init__(self, num_items: int, batch_size: int, seed: int, epoch: int, start_batch: int = 0,
                 shuffle: bool = True) -> None:
        if num_items < batch_size:
            raise DatasetError(f"the train split holds {num_items} samples, fewer than one batch of {batch_size}; "
                               "lower batch_size or generate more data")
        self.num_items = num_items
        self.batch_size = batch_size
        self.seed = seed
        self.epoch = epoch
        self.start_batch = start_batch
        self.shuffle = shuffle

    @property
    def batches_per_epoch(self) -> int:
        """Full batches in one epoch."""
        return self.num_items // self.batch_size

    def order(self) -> list[int]:
        """The epoch's index order."""
        if not self.shuffle:
            return list(range(self.num_items))
        gen = torch.Generator().manual_seed(epoch_seed(self.seed, self.epoch))
        return torch.randperm(self.num_items, generator=gen).tolist()

    def __iter__(self) -> Iterator[list[int]]:
        order = self.order()
        for b in range(self.start_batch, self.batches_per_epoch):
            yield order[b * self.batch_size:(b + 1) * self.batch_size]

    def __len__(self) -> int:
        return max(0, self.batches_per_epoch - self.start_batch)


def epoch_seed(seed: int, epoch: int) -> int:
    """A 63-bit seed for one epoch's shuffling and workers, derived from the run seed."""
    return int(np.random.SeedSequence([seed, epoch]).generate_state(2, np.uint64)[0] >> np.uint64(1))


def seed_worker(worker_id: int) -> None:
    """DataLoader worker_init_fn: seed numpy and random in each worker from torch's per-worker seed.

    torch seeds each worker with base_seed + worker_id, base_seed drawn from the loader's seeded generator,
    so the workers' streams are reproducible; the readers draw nothing today, this keeps future augmentation so.
    """
    worker_seed = torch.initial_seed() % 2**32
    np.random.seed(worker_seed)  # noqa: NPY002 - the worker's own process-global stream, seeded on purpose
    random.seed(worker_seed)


def make_loader(dataset: Dataset, sampler: Sampler[list[int]], num_workers: int, seed: int,
                pin_memory: bool = False) -> DataLoader:
    """A DataLoader over `sampler`'s batches with seeded workers."""
    return DataLoader(dataset, batch_sampler=sampler, num_workers=num_workers, worker_init_fn=seed_worker,
                      generator=torch.Generator().manual_seed(seed), pin_memory=pin_memory,
                      prefetch_factor=4 if num_workers else None, persistent_workers=False)


def subset_indices(num_items: int, count: int) -> list[int]:
    """`count` indices spread evenly over [0, num_items) (all of them when count >= num_items)."""
    if count <= 0 or count >= num_items:
        return list(range(num_items))
    return sorted({int(i) for i in np.linspace(0, num_items - 1, count).round()})
