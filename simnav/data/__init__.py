"""Synthetic stereo datasets: generation (`simnav gen-data`), the on-disk layout and its numpy codecs (no torch).

The torch Datasets that read these folders (and DrivingStereo's) are in simnav.training: `sim_dataset`,
`drivingstereo`.
"""

from simnav.data.generate import GenerationReport, VerifyReport, generate_dataset, verify_dataset
from simnav.data.layout import DatasetError

__all__ = ["DatasetError", "GenerationReport", "VerifyReport", "generate_dataset", "verify_dataset"]
