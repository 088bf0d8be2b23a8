"""Accuracy benchmark: how close `fidmark.estimate` puts the ibug68 markers to the truth, on
synthetic ICT FaceKit scans (synth.py) and on the real scan james (james.py).

Each point's error is measured in millimetres and, as in the seed paper, in % of the distance
from the scan's centroid to the true point. The paper's bars:

- synthetic, over the well-defined points (eye corners 36, 39, 42, 45; nose tip 30, alar
  bases 31 and 35, subnasale 33; mouth corners 48, 54): mean <= 1.3 %, max <= 2.7 %, where
  max is the largest per-point mean over the scans (the worst single error is shown too);
- james, over points 17-67 (all but the jaw line): mean <= 2.2 %.

A scan on which estimate raises `fidmark.FidmarkError` (e.g. `EstimateError`, "this does not
look like a face") is a failure: it counts in the success rate, not in the errors.

    .venv/bin/python bench/accuracy/run.py [--actors 20] [--expressions 3] [--seed 0]
                                           [--quick] [--per-point] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import fidmark

sys.path.insert(0, str(Path(__file__).resolve().parent))
import james  # noqa: E402
import synth  # noqa: E402
from scan import GROUPS, IBUG_COUNT, Scan  # noqa: E402

WELL_DEFINED = [36, 39, 42, 45, 30, 31, 33, 35, 48, 54]
JAMES_POINTS = list(range(17, 68))
BARS = {"synthetic": {"mean_pct": 1.3, "max_pct": 2.7}, "james": {"mean_pct": 2.2}}


@dataclass
class Outcome:
    """One scan through estimate: its per-point errors, or why it failed."""

    scan: str
    seconds: float
    failure: str | None = None
    mm: np.ndarray | None = None  # (68,)
    pct: np.ndarray | None = None  # (68,)
    timings_ms: dict = field(default_factory=dict)
    details: dict = field(default_factory=dict)


def measure(scan: Scan, surface_fit: bool = True) -> Outcome:
    """Runs estimate on the scan and scores its ibug68 markers against the truth."""
    start = time.perf_counter()
    try:
        result = fidmark.estimate(
            scan.positions, scan.triangles, markers="ibug68", surface_fit=surface_fit
        )
    except fidmark.FidmarkError as error:
        return Outcome(scan.name, time.perf_counter() - start, failure=str(error))
    seconds = time.perf_counter() - start
    mm, pct = scan.errors(ibug_positions(result.markers))
    return Outcome(scan.name, seconds, mm=mm, pct=pct, timings_ms=dict(result.timings_ms))


def ibug_positions(markers) -> np.ndarray:
    """The estimated points in ibug68 order, found by name (ibug_00 .. ibug_67)."""
    row = {name: i for i, name in enumerate(markers.names)}
    order = [row[f"ibug_{i:02d}"] for i in range(IBUG_COUNT)]
    return np.asarray(markers.positions, dtype=np.float64)[order]


def synthetic_outcomes(actors: int, expressions: int, seed: int, surface_fit: bool) -> list[Outcome]:
    kit = synth.FaceKit.load()
    outcomes = []
    for actor in range(actors):
        for expression in list(synth.EXPRESSIONS)[:expressions]:
            scan = synth.make_scan(kit, seed, actor, expression)
            outcome = measure(scan, surface_fit)
            outcome.details = {
                "unit": scan.details["unit"],
                "side_view_degrees": scan.details["side_view_degrees"],
                "truth_seen": int(scan.details["truth_seen"].sum()),
            }
            outcomes.append(outcome)
            progress(outcome, WELL_DEFINED)
    return outcomes


def progress(outcome: Outcome, points: list[int]) -> None:
    if outcome.failure:
        status = f"FAILED: {outcome.failure}"
    else:
        status = f"headline points mean {outcome.pct[points].mean():.2f}% ({outcome.mm[points].mean():.2f} mm)"
    print(f"  {outcome.scan:30s} {outcome.seconds:6.2f} s  {status}", file=sys.stderr, flush=True)


def error_stats(mm: np.ndarray, pct: np.ndarray) -> dict:
    return {
        "mean_mm": float(mm.mean()),
        "max_mm": float(mm.max()),
        "mean_pct": float(pct.mean()),
        "max_pct": float(pct.max()),
    }


def summarize(outcomes: list[Outcome], headline_points: list[int], bar: dict) -> dict:
    """The report of one set of scans: success, errors per group and per point, the headline
    against its bar, and the median time of each stage."""
    ok = [o for o in outcomes if o.failure is None]
    summary = {
        "scans": len(outcomes),
        "succeeded": len(ok),
        "success_rate": len(ok) / len(outcomes) if outcomes else 0.0,
        "failures": [{"scan": o.scan, "error": o.failure} for o in outcomes if o.failure],
        "seconds_median": statistics.median(o.seconds for o in outcomes) if outcomes else None,
        "timings_ms_median": median_timings(ok),
        "per_scan": [
            {
                "scan": o.scan,
                "success": o.failure is None,
                "seconds": o.seconds,
                "headline_mean_pct": None if o.failure else float(o.pct[headline_points].mean()),
                **o.details,
            }
            for o in outcomes
        ],
    }
    if not ok:
        return summary
    mm, pct = np.array([o.mm for o in ok]), np.array([o.pct for o in ok])
    groups = {name: error_stats(mm[:, list(g)], pct[:, list(g)]) for name, g in GROUPS.items()}
    summary["groups"] = {**groups, "all": error_stats(mm, pct)}
    point_means = pct.mean(axis=0)
    headline = {
        "points": headline_points,
        "mean_pct": float(pct[:, headline_points].mean()),
        "max_pct": float(point_means[headline_points].max()),
        "worst_single_pct": float(pct[:, headline_points].max()),
        "mean_mm": float(mm[:, headline_points].mean()),
        "bar": bar,
    }
    headline["meets_bar"] = all(headline[key] <= limit for key, limit in bar.items())
    summary["headline"] = headline
    summary["per_point"] = [
        {
            "point": i,
            "mean_mm": float(mm[:, i].mean()),
            "mean_pct": float(point_means[i]),
            "max_pct": float(pct[:, i].max()),
        }
        for i in range(IBUG_COUNT)
    ]
    return summary


def median_timings(outcomes: list[Outcome]) -> dict:
    stages = {stage for o in outcomes for stage in o.timings_ms}
    return {
        stage: statistics.median(o.timings_ms[stage] for o in outcomes if stage in o.timings_ms)
        for stage in sorted(stages)
    }


def print_set(name: str, summary: dict) -> None:
    print(
        f"\n{name}: {summary['succeeded']}/{summary['scans']} scans succeeded "
        f"({100 * summary['success_rate']:.0f}%), estimate median {summary['seconds_median']:.2f} s"
    )
    for failure in summary["failures"]:
        print(f"  failed: {failure['scan']}: {failure['error']}")
    if "groups" not in summary:
        return
    print(f"  {'group':12s} {'points':>7s} {'mean mm':>8s} {'max mm':>7s} {'mean %':>7s} {'max %':>6s}")
    for group, stats in summary["groups"].items():
        points = GROUPS.get(group, range(IBUG_COUNT))
        print(
            f"  {group:12s} {f'{points.start}-{points.stop - 1}':>7s} {stats['mean_mm']:8.2f} "
            f"{stats['max_mm']:7.2f} {stats['mean_pct']:7.2f} {stats['max_pct']:6.2f}"
        )
    h = summary["headline"]
    limits = ", ".join(f"{key.replace('_pct', '')} <= {limit}%" for key, limit in h["bar"].items())
    print(
        f"  headline over points {compact(h['points'])}: mean {h['mean_pct']:.2f}% ({h['mean_mm']:.2f} mm), "
        f"max of per-point means {h['max_pct']:.2f}%, worst single {h['worst_single_pct']:.2f}%; "
        f"bar {limits}: {'MET' if h['meets_bar'] else 'NOT MET'}"
    )
    stages = ", ".join(f"{stage} {ms:.0f}" for stage, ms in summary["timings_ms_median"].items())
    print(f"  stage medians (ms): {stages or 'none reported'}")


def compact(points: list[int]) -> str:
    """[17, 18, ..., 67] -> "17-67"; other lists as they are."""
    if points == list(range(points[0], points[-1] + 1)):
        return f"{points[0]}-{points[-1]}"
    return " ".join(map(str, points))


def print_per_point(sets: dict) -> None:
    names = [name for name, s in sets.items() if "per_point" in s]
    print("\nper point, mean over the successful scans:")
    print("  point " + "".join(f"{name + ' mm':>14s}{name + ' %':>13s}" for name in names))
    for i in range(IBUG_COUNT):
        row = "".join(
            f"{sets[n]['per_point'][i]['mean_mm']:14.2f}{sets[n]['per_point'][i]['mean_pct']:13.2f}" for n in names
        )
        print(f"  {i:5d} {row}")


def parse_arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--actors", type=int, default=20, help="synthetic identities (default 20)")
    parser.add_argument(
        "--expressions", type=int, default=3, choices=range(1, len(synth.EXPRESSIONS) + 1),
        help=f"expressions per identity, in the order {', '.join(synth.EXPRESSIONS)} (default 3)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="3 identities x 1 expression, and james (CI)")
    parser.add_argument("--per-point", action="store_true", help="also print the 68-row per-point table")
    parser.add_argument("--json", type=Path, help="write the whole report here")
    parser.add_argument(
        "--no-surface-fit", action="store_true",
        help="place markers by the fiducials' warp alone (the estimate before its surface fit)",
    )
    args = parser.parse_args()
    if args.quick:
        args.actors, args.expressions = 3, 1
    return args


def main() -> int:
    args = parse_arguments()
    if not hasattr(fidmark, "estimate"):
        print(f"this fidmark ({fidmark.__version__}) has no estimate(): install a newer wheel", file=sys.stderr)
        return 2
    if not synth.ICT.exists():
        print(f"ICT FaceKit data not found at {synth.ICT}", file=sys.stderr)
        return 2
    print(f"synthetic: {args.actors} identities x {args.expressions} expressions, seed {args.seed}", file=sys.stderr)
    synthetic = synthetic_outcomes(args.actors, args.expressions, args.seed, not args.no_surface_fit)
    sets = {"synthetic": summarize(synthetic, WELL_DEFINED, BARS["synthetic"])}
    if (james.JAMES / "james.obj").exists():
        outcome = measure(james.load_scan(), not args.no_surface_fit)
        progress(outcome, JAMES_POINTS)
        sets["james"] = summarize([outcome], JAMES_POINTS, BARS["james"])
    else:
        print(f"james not found in {james.JAMES} (scripts/setup.sh downloads it): skipped", file=sys.stderr)

    for name, summary in sets.items():
        print_set(name, summary)
    if args.per_point:
        print_per_point(sets)
    if args.json:
        expressions = list(synth.EXPRESSIONS)[: args.expressions]
        settings = {
            "actors": args.actors, "expressions": expressions, "seed": args.seed,
            "surface_fit": not args.no_surface_fit,
        }
        report = {"fidmark": fidmark.__version__, "settings": settings, "sets": sets}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
