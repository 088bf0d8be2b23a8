"""Peer suite: each pipeline stage, fidmark against the peer a user would otherwise assemble,
on synthetic raw face scans of 50k, 200k, 1M and 2M triangles, side by side in one run.

- cleanup:      fidmark.clean        vs PyMeshLab's equivalent filters (bench/cleanup)
- registration: fidmark.align        vs Open3D FPFH + RANSAC + point-to-plane ICP (bench/align)
- curvature:    fidmark.curvature    vs libigl principal_curvature and trimesh's discrete
                                        mean + Gaussian curvature measures
- estimate:     fidmark.estimate     (no peer; its stages from result.timings_ms)

Every tool runs on every size in a process of its own (worker.py), on the same files
(scans.py), `--runs` times (`--large-runs` from 1M triangles up); the median, the ratio
fidmark / peer, the peak resident memory and, per stage, the growth exponent (the log-log
slope of median time against triangles over all sizes; 1.0 is linear) are printed.

    .venv-bench/bin/python bench/suite/run.py [--sizes 50k,200k,1m,2m] [--runs 5]
                                              [--large-runs 3] [--quick] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import benchpath  # noqa: E402
from scans import ScanInfo, ScanMaker, parse_size  # noqa: E402
from stages import ESTIMATE_STAGES, MEASURES  # noqa: E402

LARGE = 1_000_000  # from here on a size gets --large-runs
STAGES = tuple(dict.fromkeys(stage for stage, _ in MEASURES))
# Registration and curvature work on the cleaned scan, cleanup and estimate on the raw one.
CLEAN_INPUT = {"registration", "curvature"}


@dataclass
class Result:
    """One tool on one stage and size, over all its runs."""

    stage: str
    tool: str
    size: str
    triangles: int  # of the stage's input
    times: list[float] = field(default_factory=list)
    calls: list[dict] = field(default_factory=list)  # what each worker call produced
    skipped: str | None = None
    peak_rss_mib: float | None = None

    @property
    def median(self) -> float | None:
        return statistics.median(self.times) if self.times and not self.skipped else None

    @property
    def details(self) -> dict:
        return self.calls[-1] if self.calls else {}

    def add(self, call: dict) -> None:
        self.times += call["times"]
        self.calls.append(call["details"])
        self.skipped = call["skipped"]
        self.peak_rss_mib = max(self.peak_rss_mib or 0.0, call["peak_rss_mib"])


def run_worker(stage: str, tool: str, folder: Path, runs: int, budget: float) -> dict:
    """Times one tool on one stage and scan in a fresh process; a crash is reported, not fatal."""
    command = [sys.executable, str(HERE / "worker.py"), stage, tool, str(folder),
               "--runs", str(runs), "--budget", str(budget)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {"times": [], "details": {}, "skipped": f"failed: {last}", "peak_rss_mib": 0.0}
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure_size(info: ScanInfo, folder: Path, stages: list[str], runs: int, budget: float,
                 load: list[float]) -> list[Result]:
    """Every tool on one scan, `runs` rounds of one call each, fidmark and its peers taking
    turns: the machine is shared, and a burst of someone else's work then slows every tool
    a little instead of one tool a lot. A tool skipped or failed once is not run again. The
    1-minute load average after each call is appended to `load`."""
    results = {
        (stage, tool): Result(stage, tool, info.label,
                              info.clean_triangles if stage in CLEAN_INPUT else info.raw_triangles)
        for stage, tool in MEASURES if stage in stages
    }
    for round_ in range(runs):
        for (stage, tool), result in results.items():
            if result.skipped:
                continue
            result.add(run_worker(stage, tool, folder, 1, budget))
            load.append(os.getloadavg()[0])
            status = result.skipped or milliseconds(result.times[-1])
            print(f"  {info.label:5s} run {round_ + 1}/{runs} {stage:13s} {tool:10s} {status}",
                  file=sys.stderr, flush=True)
    return list(results.values())


def growth_exponent(results: list[Result]) -> float | None:
    """Least-squares slope of log(median time) against log(triangles); None below two sizes."""
    points = [(math.log(r.triangles), math.log(r.median)) for r in results if r.median]
    if len(points) < 2:
        return None
    x, y = np.array(points).T
    return float(np.polyfit(x, y, 1)[0])


def rotation_error_degrees(found: list[list[float]], truth: list[list[float]]) -> float:
    """Angle between the rotations of two similarity transforms (their scale divided out)."""
    def rotation(m):
        linear = np.asarray(m)[:3, :3]
        return linear / np.cbrt(np.linalg.det(linear))

    r = rotation(found) @ rotation(truth).T
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))


def estimate_stage_times(result: Result, stage: str) -> list[float]:
    """Seconds of one estimate stage in every run (from result.timings_ms)."""
    return [t for call in result.calls for t in call["stage_seconds"][stage]]


def curvature_agreement(folder: Path) -> float | None:
    """Pearson correlation of fidmark's and libigl's mean curvature where both fitted: a check
    that the two compute the same quantity, not a measure of which is right."""
    try:
        a, b = np.load(folder / "mean-fidmark.npy"), np.load(folder / "mean-libigl.npy")
    except FileNotFoundError:
        return None
    both = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[both], b[both])[0, 1])


# --- report ------------------------------------------------------------------------------


def milliseconds(seconds: float | None) -> str:
    return "-" if seconds is None else f"{1e3 * seconds:,.0f} ms"


def ratio_text(fidmark: Result, peer: Result) -> str:
    if fidmark.median is None or peer.median is None:
        return "-"
    ratio = fidmark.median / peer.median
    return f"{ratio:.2f} ({1 / ratio:.1f}x faster)" if ratio < 1 else f"{ratio:.2f} ({ratio:.1f}x slower)"


def peer_text(peer: Result) -> str:
    if peer.skipped:
        return f"{peer.tool} skipped ({peer.skipped})"
    return f"{peer.tool} {milliseconds(peer.median)}"


def rss(result: Result) -> str:
    return "-" if result.peak_rss_mib is None else f"{result.peak_rss_mib:,.0f}"


def notes(stage: str, fidmark: Result, peer: Result | None, info: ScanInfo, folder: Path) -> str:
    """What the stage produced, so that speed is not bought with a wrong answer."""
    if stage == "registration" and "scan_to_template" in fidmark.details:
        reference = info.reference_scan_to_template
        errors = [f"{r.tool} {rotation_error_degrees(r.details['scan_to_template'], reference):.1f} deg"
                  for r in (fidmark, peer) if r and "scan_to_template" in r.details]
        return "rotation off the landmark fit: " + ", ".join(errors)
    if stage == "curvature" and peer and peer.tool == "libigl":
        r = curvature_agreement(folder)
        return "" if r is None else f"mean curvature vs libigl: r = {r:.2f}"
    if stage == "estimate" and fidmark.times:
        return ", ".join(f"{s} {milliseconds(statistics.median(estimate_stage_times(fidmark, s)))}"
                         for s in ESTIMATE_STAGES)
    return ""


COLUMNS = ("stage", "size", "triangles", "fidmark", "peer", "fidmark / peer", "peak MiB (fidmark / peer)", "notes")
WIDTHS = (13, 5, 10, 10, 34, 20, 26, 0)


def table_rows(results: list[Result], infos: dict[str, ScanInfo], folders: dict[str, Path],
               stages: list[str]) -> list[tuple[str, ...]]:
    """One row per stage, size and peer (fidmark repeated for each of its peers)."""
    by_key = {(r.stage, r.tool, r.size): r for r in results}
    rows = []
    for stage in stages:
        peers = [tool for s, tool in MEASURES if s == stage][1:]
        for size in infos:
            fidmark = by_key[(stage, "fidmark", size)]
            for peer in [by_key[(stage, tool, size)] for tool in peers] or [None]:
                rows.append((
                    stage, size, f"{fidmark.triangles:,}", fidmark.skipped or milliseconds(fidmark.median),
                    peer_text(peer) if peer else "none", ratio_text(fidmark, peer) if peer else "-",
                    f"{rss(fidmark)} / {rss(peer) if peer else '-'}",
                    notes(stage, fidmark, peer, infos[size], folders[size]),
                ))
    return rows


def growth_rows(results: list[Result], stages: list[str]) -> list[tuple[str, str]]:
    rows = []
    for stage in stages:
        slopes = []
        for tool in (tool for s, tool in MEASURES if s == stage):
            slope = growth_exponent([r for r in results if r.stage == stage and r.tool == tool])
            slopes.append(f"{tool} {'-' if slope is None else f'{slope:.2f}'}")
        rows.append((stage, ", ".join(slopes)))
    return rows


def print_text(rows, growth) -> None:
    def line(cells):
        return " ".join(cell.rjust(w) if w and i in (2, 3) else cell.ljust(w)
                        for i, (cell, w) in enumerate(zip(cells, WIDTHS))).rstrip()

    print("\n" + line(COLUMNS))
    for row in rows:
        print(line(row))
    print("\ngrowth exponent (log-log slope of median time vs triangles over the sizes; 1.0 is linear):")
    for stage, slopes in growth:
        print(f"  {stage:13s} {slopes}")


def print_markdown(rows, growth) -> None:
    print("\n| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print("\n| stage | growth exponent (1.0 is linear) |\n|---|---|")
    for stage, slopes in growth:
        print(f"| {stage} | {slopes} |")


def machine() -> dict:
    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor())
    memory_kib = next(int(line.split()[1]) for line in Path("/proc/meminfo").read_text().splitlines()
                      if line.startswith("MemTotal"))
    return {"cpu": model, "cores": os.cpu_count(), "memory_gib": round(memory_kib / 2**20, 1),
            "python": platform.python_version(), "system": platform.platform()}


def growth_table(results: list[Result]) -> dict:
    return {stage: {tool: growth_exponent([r for r in results if r.stage == stage and r.tool == tool])
                    for s, tool in MEASURES if s == stage} for stage in STAGES}


# --- main --------------------------------------------------------------------------------


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="50k,200k,1m,2m", help="triangle counts (default 50k,200k,1m,2m)")
    parser.add_argument("--runs", type=int, default=5, help="timed runs per tool and size (default 5)")
    parser.add_argument("--large-runs", type=int, default=3, help=f"runs from {LARGE:,} triangles up (default 3)")
    parser.add_argument("--budget", type=float, default=120.0,
                        help="seconds one trimesh call may take before it is skipped (default 120)")
    parser.add_argument("--quick", action="store_true", help="50k and 200k, one run each")
    parser.add_argument("--stages", default=",".join(STAGES), help="subset of " + ",".join(STAGES))
    parser.add_argument("--workdir", type=Path, help="keep the scans here and reuse them (default: temporary)")
    parser.add_argument("--json", type=Path, help="write every run, median and exponent here")
    parser.add_argument("--markdown", action="store_true", help="print the tables as Markdown too")
    args = parser.parse_args()
    if args.quick:
        args.sizes, args.runs, args.large_runs = "50k,200k", 1, 1
    return args


def main() -> int:
    args = parse_args()
    if not (benchpath.ICT / "neutral.obj").exists():
        sys.exit(f"ICT FaceKit data not found at {benchpath.ICT}")
    stages = args.stages.split(",")
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        root = args.workdir or Path(scratch)
        maker = ScanMaker()
        infos, folders, results, load = {}, {}, [], []
        for label, triangles in (parse_size(text) for text in args.sizes.split(",")):
            folders[label] = root / label
            infos[label] = info = maker.prepare(folders[label], label, triangles)
            print(f"scan {label}: {info.raw_triangles:,} triangles raw, {info.clean_triangles:,} clean, "
                  f"{info.raw_vertices:,} vertices, {info.spacing_mm:.2f} mm spacing", file=sys.stderr, flush=True)
            runs = args.large_runs if triangles >= LARGE else args.runs
            results += measure_size(info, folders[label], stages, runs, args.budget, load)
        minutes = (time.perf_counter() - started) / 60
        print(f"\npeer suite: {', '.join(infos)}; runs per tool and size: {args.runs} "
              f"({args.large_runs} from {LARGE:,} triangles); {minutes:.1f} min; "
              f"{machine()['cores']} cores, {machine()['cpu']}; load average during the run: "
              f"mean {statistics.mean(load):.1f}, max {max(load):.1f}")
        shown = [s for s in STAGES if s in stages]
        rows, growth = table_rows(results, infos, folders, shown), growth_rows(results, shown)
        print_text(rows, growth)
        if args.markdown:
            print_markdown(rows, growth)
        if args.json:
            write_json(args, minutes, load, infos, folders, results)
    return 0


def write_json(args, minutes, load, infos, folders, results) -> None:
    report = {
        "machine": machine(),
        "arguments": {k: str(v) for k, v in vars(args).items()},
        "minutes": minutes,
        "load_average_samples": load,
        "scans": {label: asdict(info) for label, info in infos.items()},
        "results": [{**asdict(r), "median": r.median} for r in results],
        "curvature_agreement_with_libigl": {label: curvature_agreement(folder) for label, folder in folders.items()},
        "growth_exponent": growth_table(results),
    }
    args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    sys.exit(main())
