import sys
from pathlib import Path

# The small worlds and the fast config overrides of the trial tests.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "trials"))
