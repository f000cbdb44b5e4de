"""Which renderer a dataset and a checkpoint's training data record, and the warning when they differ."""

from __future__ import annotations

import json
from pathlib import Path

from simnav.config import RENDER_PARITY
from simnav.data.layout import CALIB
from simnav.training.data import dataset_fingerprint, renderer_warning, trained_renderers
from simnav.training.sim_dataset import calib_renderer


def _extra(*parts: dict) -> dict:
    """Checkpoint metadata whose training data are `parts` (dataset fingerprints)."""
    return {"dataset": parts[0] if len(parts) == 1 else {"datasets": list(parts)}}


def test_calib_renderer_reads_old_and_new_records() -> None:
    assert calib_renderer({"renderer": "tiny"}) == ("tiny", RENDER_PARITY)  # TinyRenderer was the reference
    assert calib_renderer({"renderer": "egl"}) == ("egl", None)  # raw plugin images before the contract
    assert calib_renderer({"renderer": "egl", "renderer_parity": RENDER_PARITY}) == ("egl", RENDER_PARITY)


def test_fingerprint_records_the_renderer(tmp_path: Path) -> None:
    (tmp_path / CALIB).write_text(json.dumps({"renderer": "egl", "renderer_parity": RENDER_PARITY}))
    fp = dataset_fingerprint(tmp_path, ["a", "b"])
    assert (fp["renderer"], fp["renderer_parity"]) == ("egl", RENDER_PARITY)
    assert trained_renderers(_extra(fp)) == [("egl", RENDER_PARITY)]
    assert trained_renderers({}) == []  # an older checkpoint: nothing recorded


def test_warning_only_when_renderers_differ_without_parity() -> None:
    tiny_old = {"renderer": "tiny"}
    egl_new = {"renderer": "egl", "renderer_parity": RENDER_PARITY}
    egl_raw = {"renderer": "egl"}
    # Unrecorded training data count as TinyRenderer's (every shipped checkpoint was trained on it).
    assert renderer_warning({}, tiny_old, "ck.pt", "data") == ""
    assert renderer_warning({}, egl_new, "ck.pt", "data") == ""
    message = renderer_warning({}, egl_raw, "ck.pt", "data")
    assert "ck.pt" in message and "data" in message and "egl" in message
    assert renderer_warning(_extra(egl_raw), egl_raw, "ck.pt", "data") == ""
    assert renderer_warning(_extra(tiny_old, egl_raw), tiny_old, "ck.pt", "data") != ""
