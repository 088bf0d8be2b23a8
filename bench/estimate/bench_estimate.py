"""Full estimate on ~100k-vertex raw scans: median time of the whole call and of each stage.

The scans are the accuracy benchmark's synthetic ones (bench/accuracy/synth.py: an ICT FaceKit
actor resampled by two depth cameras, with noise, every cleanup defect, a random pose and
unit), sampled 0.85 mm apart instead of 1.2 mm so that each has about 100k vertices. Each scan
is estimated `--runs` times after one warm-up call; generating the scans is not timed.

    .venv/bin/python bench/estimate/bench_estimate.py [--scans 3] [--runs 5]

Target (the estimate issue): <= 1.5 s for the whole call on the project's 2-core machine.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import fidmark

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "accuracy"))
import synth  # noqa: E402

STAGES = ("cleanup", "align", "curvature", "fiducials", "markers")
TARGET_MS = 1500.0
DENSE = synth.Scanner(spacing=0.085)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=3, help="synthetic actors (default 3)")
    parser.add_argument("--runs", type=int, default=5, help="timed calls per scan (default 5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--no-surface-fit", action="store_true",
        help="markers by the fiducials' warp alone (the estimate before its surface fit)",
    )
    args = parser.parse_args()

    kit = synth.FaceKit.load()
    totals: list[float] = []
    stages: dict[str, list[float]] = {s: [] for s in STAGES}
    vertex_counts = []
    for actor in range(args.scans):
        scan = synth.make_scan(kit, args.seed, actor, "mild_smile", scanner=DENSE)
        vertex_counts.append(len(scan.positions))
        options = {"markers": "mocap", "surface_fit": not args.no_surface_fit}
        fidmark.estimate(scan.positions, scan.triangles, **options)  # warm-up
        for _ in range(args.runs):
            started = time.perf_counter()
            result = fidmark.estimate(scan.positions, scan.triangles, **options)
            totals.append(1e3 * (time.perf_counter() - started))
            for stage in STAGES:
                stages[stage].append(result.timings_ms[stage])
        print(
            f"{scan.name}: {len(scan.positions)} vertices, {len(scan.triangles)} triangles, "
            f"median {statistics.median(totals[-args.runs:]):.0f} ms",
            file=sys.stderr,
        )

    total = statistics.median(totals)
    print(
        f"{len(totals)} estimates on {args.scans} scans of {min(vertex_counts)}-{max(vertex_counts)} "
        f"vertices: median {total:.0f} ms (target <= {TARGET_MS:.0f} ms: "
        f"{'met' if total <= TARGET_MS else 'NOT MET'})"
    )
    for stage in STAGES:
        median = statistics.median(stages[stage])
        print(f"  {stage:10s} {median:7.0f} ms  {100 * median / total:5.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
