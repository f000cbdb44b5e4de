"""Cost volumes of a frozen front end, computed once per sample, for training the encoder and decoder alone.

With `freeze_front_end` a run keeps the feature extractor, channel reduction and cost volume of its initial
weights and trains only the encoder and the octree decoder. Their input, the (P, h, w) cost volume of each
sample, then never changes, so it is computed once and stored in the run folder; on the project's 2 CPU cores
an encoder-and-decoder step sees 17-27x the samples per second of a whole one (benchmarks/train.py; the runs'
logs), which is what a CPU run needs to see many epochs (docs/usage.md, "Training").

Files, per split, in `<run>/volume_cache/`:
    {split}-volumes.npy   float16 (N, P, h, w) cost volumes (a numpy memmap)
    {split}-grids.npy     uint8 (N, bytes) the occupancy pyramid of each sample, levels 1..4 packed as bits
    {split}.json          the sample ids, the front end's weight hash, shapes and how many rows are done
A run on several datasets keeps one cache per dataset and split, named {split}-{k} (k = the position of the
dataset among those that hold that split, in the order given).

Building is resumable: rows are written in chunks and the json records how many are done, so a killed run
continues where it stopped; a cache made by other front-end weights or for other samples is rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Subset

from simnav.data import DatasetError
from simnav.io import atomic_write_bytes
from simnav.perception.stereovoxelnet import StereoVoxelNet
from simnav.training.data import JoinedDataset
from simnav.training.modes import FRONT_END_MODULES, evaluating
from simnav.training.sim_dataset import SimStereoDataset
from simnav.voxels import NUM_LEVELS

log = logging.getLogger(__name__)

CACHE_DIR = "volume_cache"
_FORMAT = "simnav-volume-cache/1"
# The json (with every id) is rewritten after this many rows, not after every batch.
_ROWS_PER_RECORD = 256


def front_end_parameters(model: StereoVoxelNet) -> list[torch.nn.Parameter]:
    """The weights `freeze_front_end` keeps fixed: feature extractor, channel reduction, cost volume."""
    return [p for name in FRONT_END_MODULES for p in getattr(model, name).parameters()]


def front_end_hash(model: StereoVoxelNet) -> str:
    """sha256 over the front end's weights and BatchNorm statistics (what decides the cached volumes)."""
    digest = hashlib.sha256()
    for name in FRONT_END_MODULES:
        for key, tensor in sorted(getattr(model, name).state_dict().items()):
            digest.update(f"{name}.{key}".encode())
            digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


class CachedVolumeDataset(Dataset):
    """One split's cached cost volumes and occupancy pyramids.

    Items: {"id": str, "volume": (P, h, w) float32, "voxel_grid": [4 x (g, g, g) float32 0/1], g = 8..64}, the
    same "voxel_grid" a `SimStereoDataset` item holds.
    """

    def __init__(self, folder: Path, split: str, meta: dict[str, Any]) -> None:
        self.ids: list[str] = list(meta["ids"])
        self.sizes: list[int] = list(meta["grid_sizes"])
        self.volumes = np.load(folder / f"{split}-volumes.npy", mmap_mode="r")
        self.grids = np.load(folder / f"{split}-grids.npy", mmap_mode="r")

    def __len__(self) -> int:
        return len(self.ids)

    def __getitem__(self, index: int) -> dict[str, Any]:
        bits = np.unpackbits(self.grids[index])
        grids, start = [], 0
        for g in self.sizes:
            grids.append(torch.from_numpy(bits[start:start + g ** 3].reshape(g, g, g).astype(np.float32)))
            start += g ** 3
        return {"id": self.ids[index], "volume": torch.from_numpy(self.volumes[index].astype(np.float32)),
                "voxel_grid": grids}


def build_volume_cache(model: StereoVoxelNet, dataset: SimStereoDataset | JoinedDataset, folder: Path, split: str,
                       device: torch.device, batch_size: int = 8, num_workers: int = 1,
                       progress: bool = True) -> CachedVolumeDataset | JoinedDataset:
    """Compute (or finish, or reuse) the cache of one split and open it.

    Args:
        model: the network whose front end makes the volumes (its mode is restored afterwards).
        dataset: the split's images and occupancy, at the network's input size; its `ids` key the cache. A
            JoinedDataset gets one cache per part (`{split}-{k}`), joined the same way.
        folder: `<run>/volume_cache`.
        split: name used for the files ("train", "val").
        device: where the front end runs.
        batch_size: samples per front-end pass.
        num_workers: DataLoader worker processes reading the samples.
        progress: show a tqdm bar on stderr.

    Returns:
        The cached split (a JoinedDataset of cached parts for a JoinedDataset).
    """
    if isinstance(dataset, JoinedDataset):
        return JoinedDataset([build_volume_cache(model, part, folder, f"{split}-{k}", device, batch_size,
                                                 num_workers, progress) for k, part in enumerate(dataset.parts)])
    ids = dataset.ids
    folder.mkdir(parents=True, exist_ok=True)
    meta_path = folder / f"{split}.json"
    wanted = {"format": _FORMAT, "front_end_sha256": front_end_hash(model), "ids": list(ids)}
    meta = _read_meta(meta_path)
    if meta is not None and all(meta.get(k) == v for k, v in wanted.items()):
        if meta["rows_done"] >= len(ids):
            return CachedVolumeDataset(folder, split, meta)
        log.info("volume cache %s: continuing at row %d of %d", split, meta["rows_done"], len(ids))
    else:
        if meta is not None:
            log.info("volume cache %s was made by other front-end weights or samples; rebuilding", split)
        meta = _new_cache(model, folder, split, len(ids), wanted)
    volumes = np.load(folder / f"{split}-volumes.npy", mmap_mode="r+")
    grids = np.load(folder / f"{split}-grids.npy", mmap_mode="r+")
    done = int(meta["rows_done"])
    loader = DataLoader(Subset(dataset, range(done, len(ids))), batch_size=batch_size, shuffle=False,
                        num_workers=num_workers)
    from tqdm import tqdm

    bar = tqdm(total=len(ids), initial=done, unit="sample", disable=not progress, desc=f"cost volumes ({split})",
               dynamic_ncols=True)
    with evaluating(model), torch.inference_mode(), bar:
        for batch in loader:
            if list(batch["id"]) != list(ids[done:done + len(batch["id"])]):
                raise DatasetError(f"volume cache {split}: the dataset served samples other than its ids (a bad "
                                   "sample was skipped); fix or regenerate it (on_error=raise names the file)")
            volume = model.front_end(batch["left"].to(device), batch["right"].to(device))
            n = volume.shape[0]
            volumes[done:done + n] = volume.float().cpu().numpy().astype(np.float16)
            flat = [g.numpy().reshape(n, -1) > 0.5 for g in batch["voxel_grid"]]
            grids[done:done + n] = np.packbits(np.concatenate(flat, axis=1), axis=1)
            done += n
            bar.update(n)
            if done - int(meta["rows_done"]) >= _ROWS_PER_RECORD or done == len(ids):
                # Flushed before the json says so: a kill never leaves recorded rows unwritten.
                volumes.flush()
                grids.flush()
                meta["rows_done"] = done
                _write_meta(meta_path, meta)
    del volumes, grids
    return CachedVolumeDataset(folder, split, meta)


def _new_cache(model: StereoVoxelNet, folder: Path, split: str, rows: int, wanted: dict[str, Any]) -> dict[str, Any]:
    cfg = model.config
    shape = (len(model.planes), cfg.feature_height, cfg.feature_width)
    grid = cfg.grid()
    sizes = [grid.level_size(level) for level in range(1, NUM_LEVELS + 1)]
    grid_bytes = (sum(g ** 3 for g in sizes) + 7) // 8
    # The json is written last: until it names these files with rows_done 0, they are not a cache.
    (folder / f"{split}.json").unlink(missing_ok=True)
    np.lib.format.open_memmap(folder / f"{split}-volumes.npy", mode="w+", dtype=np.float16,
                              shape=(rows, *shape)).flush()
    np.lib.format.open_memmap(folder / f"{split}-grids.npy", mode="w+", dtype=np.uint8,
                              shape=(rows, grid_bytes)).flush()
    meta = {**wanted, "volume_shape": list(shape), "grid_sizes": sizes, "rows_done": 0}
    _write_meta(folder / f"{split}.json", meta)
    return meta


def _read_meta(path: Path) -> dict[str, Any] | None:
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def _write_meta(path: Path, meta: dict[str, Any]) -> None:
    atomic_write_bytes(path, json.dumps(meta).encode())
