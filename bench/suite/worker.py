"""One tool on one stage and one scan, in a process of its own, so that its peak memory is its
own and nothing one tool loaded or cached helps the next. run.py starts it; it prints one JSON
line: the timed runs, what they produced, and the process's peak resident memory.

    python bench/suite/worker.py STAGE TOOL FOLDER --runs N --budget SECONDS
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stages import MEASURES  # noqa: E402


def peak_rss_mib() -> float:
    """This process's peak resident memory. VmHWM rather than getrusage's ru_maxrss: Linux
    carries ru_maxrss over exec from the parent, so every worker would report at least the
    suite's own peak."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024  # kB
    raise RuntimeError("no VmHWM in /proc/self/status")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stage")
    parser.add_argument("tool")
    parser.add_argument("folder", type=Path)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--budget", type=float, default=float("inf"))
    args = parser.parse_args()
    measured = MEASURES[(args.stage, args.tool)](args.folder, args.runs, args.budget)
    print(json.dumps({**asdict(measured), "peak_rss_mib": peak_rss_mib()}))


if __name__ == "__main__":
    main()
