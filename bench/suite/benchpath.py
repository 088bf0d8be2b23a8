"""Makes the other benchmarks' modules importable from the suite: they are scripts in their
own folders, not a package, and the suite reuses their scanner, peers and recipes as they are."""

import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1]
REPO = BENCH.parent
ICT = REPO.parent / "shared" / "data" / "ict-facekit"

for folder in ("accuracy", "cleanup", "align"):
    if str(BENCH / folder) not in sys.path:
        sys.path.insert(0, str(BENCH / folder))
