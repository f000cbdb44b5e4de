"""Atomic output helpers: a file or a folder of files appears whole or not at all."""

from __future__ import annotations

import contextlib
import glob
import math
import os
import re
import shutil
import tempfile
from collections.abc import Collection, Iterator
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


def check_replaceable(out_dir: Path | str, names: Collection[str], what: str) -> Path:
    """Refuse, before any work, an output folder that a run of `what` may not replace whole.

    A run's folder is replaced as a whole (`replaced_output_dir`), so it may hold nothing but the files an
    earlier run of the same kind writes (`names`): `--out results` must not delete everything under results/.

    Raises:
        ConfigError: what `check_output_dir` refuses, or `out_dir` holds a file or folder not in `names`.
    """
    out_dir = check_output_dir(out_dir)
    if out_dir.is_dir():
        foreign = sorted(p.name for p in out_dir.iterdir() if p.name not in names)
        if foreign:
            more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
            a = "an" if what[:1] in "aeiou" else "a"
            raise ConfigError(f"--out {out_dir}: holds {foreign[0]!r}{more}, which {a} {what} does not write; {a} "
                              f"{what} replaces its folder whole, so name a new folder or one an earlier {what} "
                              "wrote")
    return out_dir


# Staging names carry the writer's process id, so a later run can tell the leftovers of a killed run (its process
# is gone) from the staging of a run still going: .<name>.tmp-<pid>-<random>, .<name>.old-<pid>-<random>.
_LEFTOVER = re.compile(r"\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<pid>\d+)-[^/]*")


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_leftovers(out_dir: Path | str) -> None:
    """Delete what runs killed while writing `out_dir` left beside it, and restore a run killed mid-swap.

    A SIGKILL skips every cleanup: it can leave a staging folder (`.<name>.tmp-<pid>-*`) beside `out_dir`, or,
    killed between the two renames of `replaced_output_dir`, the previous run parked in `.<name>.old-<pid>-*`
    with `out_dir` gone; that run is moved back. Leftovers of processes still running are kept.
    """
    out_dir = Path(out_dir)
    if not out_dir.parent.is_dir():
        return
    for path in sorted(out_dir.parent.glob(f".{glob.escape(out_dir.name)}.*-*")):
        match = _LEFTOVER.fullmatch(path.name)
        if match is None or match["name"] != out_dir.name or _running(int(match["pid"])):
            continue
        parked = path / out_dir.name
        if match["kind"] == "old" and parked.is_dir() and not out_dir.exists():
            os.replace(parked, out_dir)
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


@contextlib.contextmanager
def replaced_output_dir(out_dir: Path | str) -> Iterator[Path]:
    """Yield a staging folder that replaces `out_dir` as a whole only if the block succeeds.

    For outputs that are one run (a trial's folder, a render, an evaluation): a folder never holds files of two
    runs, and an interrupted or failed run leaves `out_dir` as it was (an earlier complete run, or nothing). The
    staging folder sits next to `out_dir`, so the swap is two renames; what a killed run left there is removed
    first (`remove_leftovers`). Callers check up front that `out_dir` may be replaced (`check_replaceable`).

    Raises:
        NotADirectoryError: `out_dir` exists and is not a folder.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"{out_dir} is a file, not a folder")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    remove_leftovers(out_dir)
    pid = os.getpid()
    staging = staging_dir(out_dir.parent, f".{out_dir.name}.tmp-{pid}-")
    try:
        yield staging
        old = None
        if out_dir.exists():
            old = staging_dir(out_dir.parent, f".{out_dir.name}.old-{pid}-")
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
