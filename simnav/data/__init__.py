"""Synthetic stereo datasets: generation (`simnav gen-data`), the on-disk layout, and torch readers.

`simnav.data.generate` and `simnav.data.layout` need no torch; the readers (`simnav.data.dataset`,
`simnav.data.drivingstereo`) import it, so they are imported from their modules, not from here.
"""

from simnav.data.generate import GenerationReport, VerifyReport, generate_dataset, verify_dataset
from simnav.data.layout import DatasetError

__all__ = ["DatasetError", "GenerationReport", "VerifyReport", "generate_dataset", "verify_dataset"]
