"""Atomic output helpers: a file or a folder of files appears whole or not at all."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from simnav.errors import ConfigError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def staging_dir(parent: Path, prefix: str) -> Path:
    """A new hidden folder in `parent` with the permissions a plain mkdir gives (mkdtemp alone gives 0700)."""
    path = Path(tempfile.mkdtemp(dir=parent, prefix=prefix))
    path.chmod(0o777 & ~_umask())
    return path


def staging_file(parent: Path, prefix: str, suffix: str = "") -> Path:
    """A new hidden empty file in `parent` with the permissions a plain open gives (mkstemp alone gives 0600)."""
    fd, name = tempfile.mkstemp(dir=parent, prefix=prefix, suffix=suffix)
    os.fchmod(fd, 0o666 & ~_umask())
    os.close(fd)
    return Path(name)


@contextlib.contextmanager
def atomic_output_dir(out_dir: Path | str) -> Iterator[Path]:
    """Yield a staging folder whose files are moved into `out_dir` only if the block succeeds.

    The staging folder sits next to `out_dir` (same file system, so the moves are renames). On an exception it is
    removed and `out_dir` is left as it was: a new folder is never created half-full.
    """
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = staging_dir(out_dir.parent, f".{out_dir.name}.tmp-")
    try:
        yield staging
        if not out_dir.exists():
            os.replace(staging, out_dir)
            return
        for item in staging.iterdir():
            target = out_dir / item.name
            if target.is_dir() and not item.is_dir():
                raise IsADirectoryError(f"{target} is a folder; cannot replace it with a file")
            if target.is_dir():
                shutil.rmtree(target)
            os.replace(item, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def check_output_dir(out_dir: Path | str, what: str = "--out") -> Path:
    """Refuse an output folder that cannot be made or written, before any work is done.

    Raises:
        ConfigError: `out_dir` is a file, or it (or the nearest existing folder above it) is not writable.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"{what} {out_dir}: is a file, not a folder; name a folder")
    existing = out_dir
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{what} {out_dir}: {existing} is a file, not a folder; name a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {out_dir}: {existing} is not writable; choose a folder you can write to")
    return out_dir


@contextlib.contextmanager
def replaced_output_dir(out_dir: Path | str) -> Iterator[Path]:
    """Yield a staging folder that replaces `out_dir` as a whole only if the block succeeds.

    For outputs that are one run (a trial's folder): a folder never holds files of two runs, and an interrupted
    or failed run leaves `out_dir` as it was (an earlier complete run, or nothing). The staging folder sits next
    to `out_dir`, so the swap is two renames.

    Raises:
        NotADirectoryError: `out_dir` exists and is not a folder.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"{out_dir} is a file, not a folder")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = staging_dir(out_dir.parent, f".{out_dir.name}.tmp-")
    try:
        yield staging
        old = None
        if out_dir.exists():
            old = staging_dir(out_dir.parent, f".{out_dir.name}.old-")
            os.replace(out_dir, old / out_dir.name)
        os.replace(staging, out_dir)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def finite_json(value: Any) -> Any:
    """`value` with every non-finite float (inf, nan) replaced by None, so `json.dumps` writes strict JSON (null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def atomic_write_bytes(path: Path | str, data: bytes) -> None:
    """Write `data` to `path` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = staging_file(path.parent, f".{path.name}.tmp-")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
