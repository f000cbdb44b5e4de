"""The objectives of a tune study, measured over one parameter set's simulation trials."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from simnav.experiments.rows import TrialRow

# (name, direction): the order of the study's objective values.
OBJECTIVES = (("gmacs_per_sim_s", "minimize"), ("success", "maximize"), ("collisions_per_trial", "minimize"))


class PointFailedError(RuntimeError):
    """Some simulation trials of an Optuna trial failed to run, so its objectives are not measured."""


def point_objectives(rows: Sequence[TrialRow]) -> tuple[float, float, float]:
    """(GMAC per simulated second, success rate, collisions per trial), means over the point's trials.

    Raises:
        PointFailedError: a trial failed to run, or there were none.
    """
    failed = [r for r in rows if r.outcome == "failed"]
    if failed or not rows:
        where = f"{failed[0].world} seed {failed[0].seed}: {failed[0].message}" if failed else "- seed -: no trials"
        raise PointFailedError(f"{len(failed)} of {len(rows)} simulation trials failed, e.g. {where}")
    gmacs = float(np.mean([float(r.macs_per_sim_s) / 1e9 for r in rows]))
    success = float(np.mean([1.0 if r.success else 0.0 for r in rows]))
    collisions = float(np.mean([float(r.collisions) for r in rows]))
    return gmacs, success, collisions
