"""The scan-kinds benchmark: `fidmark.estimate` on every kind of scan kinds.py makes, scored
by what matters to a user: was the result right, silently wrong, or refused?

Each scan's core error is the mean error (mm) of the well-defined points run.py's headline
uses (eye corners 36, 39, 42, 45; nose tip 30; alar bases 31, 35; subnasale 33; mouth
corners 48, 54). A scan is

- right: a result came back and its core error is at most 5 mm;
- a silent miss: a result came back and its core error is over 5 mm, the worst failure,
  because nothing tells the user;
- refused: estimate raised fidmark.FidmarkError (the reason is kept).

Split `tune` is seed 0, `held` seed 1: a split nobody tunes on. Generated scans are cached in
.cache/bench-scans/ (named by kind, seed, index and the generator's version), so a rerun only
estimates. Per kind and split the report gives the outcome counts, the core error of the
right ones (mean, median, 95th percentile), run.py's headline % over the returned ones, and
the median time, stage times and vertex count; over the whole run, how well the confidences
tell a miss from a right result (ROC AUC of 1 - confidence as a score for "core error over
5 mm", among returned results). Progress goes to stderr, the table to stdout, everything
(per scan too) to --json.

    .venv/bin/python bench/accuracy/kinds_run.py [--kinds whole_head,face_crop|all] [--count 20]
        [--split tune|held|both] [--json out/kinds.json] [--jobs 1] [--markers ibug68]
    .venv/bin/python bench/accuracy/kinds_run.py --report out/kinds.json   # its report again
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import re
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import fidmark

sys.path.insert(0, str(Path(__file__).resolve().parent))
import james  # noqa: E402
import kinds  # noqa: E402
import run  # noqa: E402
from scan import Scan  # noqa: E402

CACHE = kinds.REPO / ".cache" / "bench-scans"
SPLITS = {"tune": 0, "held": 1}
RIGHT_MM = 5.0
CORE = run.WELL_DEFINED


# ---------------------------------------------------------------------------------------------
# Scans, cached


def cache_path(kind: str, seed: int, index: int) -> Path:
    return CACHE / f"{kind}-{seed}-{index}-v{kinds.GENERATOR_VERSION}.npz"


def cached_scan(kit, kind: str, seed: int, index: int) -> tuple[Scan, float | None]:
    """Scan `index` of `kind` in split `seed`, from the cache or generated and cached, with
    the seconds its generation took (as recorded when it was made)."""
    path = cache_path(kind, seed, index)
    if not path.exists():
        start = time.perf_counter()
        scan = kinds.KINDS[kind](kit, seed, index)
        save(path, scan, time.perf_counter() - start)
    with np.load(path) as stored:
        scan = Scan(
            name=str(stored["name"]),
            positions=stored["positions"],
            triangles=stored["triangles"],
            truth=stored["truth"],
            centroid=stored["centroid"],
            mm_per_unit=float(stored["mm_per_unit"]),
            details=json.loads(str(stored["details"])),
        )
        return scan, float(stored["generation_seconds"])


def save(path: Path, scan: Scan, seconds: float) -> None:
    """Writes the scan under a temporary name first, so a worker never reads half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f".{multiprocessing.current_process().pid}.partial.npz")
    np.savez(
        partial,
        name=scan.name,
        positions=scan.positions,
        triangles=scan.triangles,
        truth=scan.truth,
        centroid=scan.centroid,
        mm_per_unit=scan.mm_per_unit,
        details=json.dumps(scan.details, default=plain),
        generation_seconds=seconds,
    )
    partial.replace(path)


def plain(value):
    """JSON for numpy values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON")


# ---------------------------------------------------------------------------------------------
# One scan through estimate


def measure(scan: Scan, kind: str, split: str, index: int, generation_seconds, markers: str) -> dict:
    """Runs estimate on the scan: the outcome, the errors and everything the result says about
    itself (alignment and marker confidences, the transform whole, the result's other parts)."""
    record = {
        "kind": kind,
        "split": split,
        "index": index,
        "scan": scan.name,
        "vertices": int(len(scan.positions)),
        "generation_seconds": generation_seconds,
        "truth_on_scan": int(np.sum(scan.details["truth_seen"])) if "truth_seen" in scan.details else None,
        "details": {key: value for key, value in scan.details.items() if key not in ("pose", "truth_seen")},
    }
    start = time.perf_counter()
    try:
        result = fidmark.estimate(scan.positions, scan.triangles, markers=markers)
    except fidmark.FidmarkError as error:
        seconds = time.perf_counter() - start
        record.update(outcome="refused", seconds=seconds, refusal=type(error).__name__, reason=str(error))
        return record
    record["seconds"] = time.perf_counter() - start
    mm, pct = scan.errors(run.ibug_positions(result.markers))
    transform = dict(result.transform)
    confidence = np.asarray(result.markers.confidence, dtype=np.float64)
    whole = json.loads(result.to_json())
    headline = run.JAMES_POINTS if kind == "james" else CORE
    record.update(
        outcome="right" if mm[CORE].mean() <= RIGHT_MM else "silent_miss",
        core_mm=float(mm[CORE].mean()),
        headline_pct=float(pct[headline].mean()),
        mm=mm.tolist(),
        pct=pct.tolist(),
        alignment_confidence=transform.get("confidence"),
        # The result's own (alignment and self-checks, the weaker), where the build has one.
        confidence=float(getattr(result, "confidence", transform.get("confidence"))),
        off_scan=list(getattr(result, "off_scan", [])),
        marker_confidence_min=float(confidence.min()),
        marker_confidence_median=float(np.median(confidence)),
        scale=transform.get("scale"),
        # Template metres per scan unit over the true ratio (the unit's): 1 when the scale is right.
        scale_over_unit=transform["scale"] / (scan.mm_per_unit / 1000.0) if "scale" in transform else None,
        coverage=transform.get("coverage"),
        relative_rms=transform.get("relative_rms"),
        distinctness=transform.get("distinctness"),
        problems=transform.get("problems"),
        timings_ms=dict(result.timings_ms),
        transform=transform,
        result={k: v for k, v in whole.items() if k not in ("markers", "fiducials", "transform")},
    )
    return record


def progress(record: dict) -> None:
    if record["outcome"] == "refused":
        status = f"refused: {record['reason']}"
    else:
        status = (
            f"{record['outcome']:11s} core {record['core_mm']:6.2f} mm, confidence "
            f"{record['alignment_confidence']:.2f} (markers median {record['marker_confidence_median']:.2f})"
        )
    made = f", made in {record['generation_seconds']:.1f} s" if record.get("generated") else ""
    print(
        f"  {record['kind']:11s} {record['scan']:40s} {record['seconds']:6.2f} s{made}  {status}",
        file=sys.stderr,
        flush=True,
    )


# ---------------------------------------------------------------------------------------------
# Running: in this process, or in worker processes


class Worker:
    """Loads ICT FaceKit once per process and runs one (kind, split, index) task at a time."""

    kit = None

    @classmethod
    def run(cls, task: tuple[str, str, int, str]) -> dict:
        kind, split, index, markers = task
        if cls.kit is None:
            cls.kit = kinds.FaceKit.load()
        generated = not cache_path(kind, SPLITS[split], index).exists()
        scan, seconds = cached_scan(cls.kit, kind, SPLITS[split], index)
        record = measure(scan, kind, split, index, seconds, markers)
        record["generated"] = generated
        return record


def run_all(tasks: list, jobs: int) -> list[dict]:
    if jobs <= 1:
        records = []
        for task in tasks:
            records.append(Worker.run(task))
            progress(records[-1])
        return records
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        records = []
        for record in pool.imap(Worker.run, tasks):
            records.append(record)
            progress(record)
        return records


# ---------------------------------------------------------------------------------------------
# The report


def summarize(records: list[dict], kind: str) -> dict:
    """One kind and split: the outcome counts and names, the right ones' core error, run.py's
    headline over the returned ones, and the median time, stage times and vertex count."""
    returned = [r for r in records if r["outcome"] != "refused"]
    right = [r for r in returned if r["outcome"] == "right"]
    core = np.array([r["core_mm"] for r in right])
    outcomes = [
        run.Outcome(r["scan"], r["seconds"], mm=np.array(r["mm"]), pct=np.array(r["pct"]), timings_ms=r["timings_ms"])
        for r in returned
    ]
    points, bar = (run.JAMES_POINTS, run.BARS["james"]) if kind == "james" else (CORE, run.BARS["synthetic"])
    headline = run.summarize(outcomes, points, bar).get("headline") if outcomes else None
    reasons: dict[str, list[str]] = {}
    for r in records:
        if r["outcome"] == "refused":
            for problem in problems_of(r["reason"]):
                reasons.setdefault(problem, []).append(r["scan"])
    return {
        "scans": len(records),
        "right": len(right),
        "right_pct": 100.0 * len(right) / len(records) if records else None,
        "silent_misses": [{"scan": r["scan"], "core_mm": r["core_mm"]} for r in returned if r["outcome"] != "right"],
        "refused": sum(r["outcome"] == "refused" for r in records),
        "refusal_reasons": reasons,
        "core_mm_right": {
            "mean": float(core.mean()),
            "median": float(np.median(core)),
            "p95": float(np.percentile(core, 95)),
        }
        if len(core)
        else None,
        "headline": headline,
        "seconds_median": statistics.median(r["seconds"] for r in records) if records else None,
        "generation_seconds_median": median([r["generation_seconds"] for r in records]),
        "timings_ms_median": run.median_timings(outcomes),
        "vertices_median": median([r["vertices"] for r in records]),
    }


def problems_of(reason: str) -> list[str]:
    """The problems a refusal names ("what: problem; problem; ..."), each with the "what" in
    front and its numbers blanked, so that the same problem groups together across scans."""
    what, _, problems = reason.partition(": ")
    named = [f"{what}: {problem}" for problem in problems.split("; ")] if problems else [what]
    return [re.sub(r"\d+(\.\d+)?", "#", problem) for problem in named]


def median(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def roc_auc(scores: np.ndarray, positive: np.ndarray) -> float | None:
    """Area under the ROC curve of `scores` as a classifier of `positive`: the chance that a
    random positive scores above a random negative (ties count half), by the ranks
    (Mann-Whitney U). None when one class is empty."""
    scores, positive = np.asarray(scores, dtype=np.float64), np.asarray(positive, dtype=bool)
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    order = np.argsort(scores, kind="mergesort")
    ranks = np.empty(len(scores))
    sorted_scores = scores[order]
    starts = np.flatnonzero(np.r_[True, sorted_scores[1:] != sorted_scores[:-1]])
    ends = np.r_[starts[1:], len(scores)]
    for start, end in zip(starts, ends):
        ranks[order[start:end]] = (start + end + 1) / 2.0  # the mean of ranks start+1 .. end
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def confidence_auc(records: list[dict]) -> dict:
    """How well each confidence tells, among returned results, a core error over 5 mm."""
    returned = [r for r in records if r["outcome"] != "refused"]
    missed = np.array([r["core_mm"] > RIGHT_MM for r in returned])
    return {
        "returned": len(returned),
        "misses": int(missed.sum()),
        "confidence": roc_auc(
            1.0 - np.array([r.get("confidence", r["alignment_confidence"]) for r in returned]), missed
        ),
        "alignment_confidence": roc_auc(1.0 - np.array([r["alignment_confidence"] for r in returned]), missed),
        "marker_confidence_median": roc_auc(1.0 - np.array([r["marker_confidence_median"] for r in returned]), missed),
    }


def totals(records: list[dict]) -> dict:
    return {
        "scans": len(records),
        "right": sum(r["outcome"] == "right" for r in records),
        "silent_misses": sum(r["outcome"] == "silent_miss" for r in records),
        "refused": sum(r["outcome"] == "refused" for r in records),
        "seconds": sum(r["seconds"] for r in records),
    }


def print_report(summaries: dict, auc: dict, total: dict) -> None:
    header = (
        f"{'kind':12s} {'split':5s} {'scans':>5s} {'right':>6s} {'miss':>5s} {'refus':>5s} "
        f"{'core mean':>9s} {'median':>7s} {'p95':>6s} {'head %':>7s} {'s/scan':>7s} {'vertices':>9s}"
    )
    print(header)
    for (kind, split), s in summaries.items():
        core = s["core_mm_right"] or {}
        headline = s["headline"]["mean_pct"] if s["headline"] else None
        print(
            f"{kind:12s} {split:5s} {s['scans']:5d} {s['right_pct']:5.0f}% {len(s['silent_misses']):5d} "
            f"{s['refused']:5d} {number(core.get('mean'), 9)} {number(core.get('median'), 7)} "
            f"{number(core.get('p95'), 6)} {number(headline, 7)} {number(s['seconds_median'], 7)} "
            f"{s['vertices_median']:9.0f}"
        )
    print("\nmedian stage times (ms) of the returned results:")
    stages = sorted({stage for s in summaries.values() for stage in s["timings_ms_median"]})
    print(f"  {'kind':12s} {'split':5s} " + " ".join(f"{stage:>10s}" for stage in stages))
    for (kind, split), s in summaries.items():
        times = " ".join(number(s["timings_ms_median"].get(stage), 10, 0) for stage in stages)
        print(f"  {kind:12s} {split:5s} {times}")
    for (kind, split), s in summaries.items():
        for miss in s["silent_misses"]:
            print(f"silent miss: {miss['scan']} ({split}): core {miss['core_mm']:.1f} mm")
    for (kind, split), s in summaries.items():
        if s["refused"]:
            scans = f"{s['refused']} scan{'s' if s['refused'] != 1 else ''}"
            print(f"refused: {kind} {split}, {scans}, naming (a scan may name several):")
        for reason, scans in s["refusal_reasons"].items():
            print(f"  {len(scans):3d}  {reason}")
    print(
        f"\ntotal: {total['scans']} scans, {total['right']} right, {total['silent_misses']} silent misses, "
        f"{total['refused']} refused; estimate {total['seconds'] / 60:.1f} min"
    )
    print(
        f"ROC AUC of 1 - confidence for a core error over {RIGHT_MM:g} mm among {auc['returned']} returned "
        f"({auc['misses']} misses): confidence {number(auc['confidence'], 0, 3)}, "
        f"alignment confidence {number(auc['alignment_confidence'], 0, 3)}, "
        f"median marker confidence {number(auc['marker_confidence_median'], 0, 3)}"
    )


def number(value, width: int, digits: int = 2) -> str:
    return f"{'-':>{width}s}" if value is None else f"{value:{width}.{digits}f}"


def library_digest() -> str:
    """The sha256 of the fidmark native module this process runs, to tell builds apart."""
    native = Path(fidmark.__file__).parent
    binaries = sorted(native.glob("*.so")) + sorted(native.glob("*.pyd"))
    return hashlib.sha256(b"".join(b.read_bytes() for b in binaries)).hexdigest() if binaries else "unknown"


def parse_arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", default="all", help=f"comma-separated, or all ({', '.join(kinds.KINDS)})")
    parser.add_argument("--count", type=int, default=20, help="scans per kind and split (default 20)")
    parser.add_argument("--split", choices=["tune", "held", "both"], default="tune")
    parser.add_argument("--json", type=Path, help="write the whole report here, per scan too")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1: estimate uses every core)")
    parser.add_argument("--markers", default="ibug68", help="the marker set to estimate (scored by its ibug_NN names)")
    parser.add_argument("--report", type=Path, help="print the report of a run saved by --json, estimating nothing")
    args = parser.parse_args()
    args.kinds = list(kinds.KINDS) if args.kinds == "all" else args.kinds.split(",")
    unknown = [k for k in args.kinds if k not in kinds.KINDS]
    if unknown:
        parser.error(f"unknown kinds: {', '.join(unknown)} (known: {', '.join(kinds.KINDS)})")
    return args


def report(records: list[dict], kind_names: list[str], splits: list[str]) -> dict:
    """Summaries per kind and split, the confidences' AUC and the totals, printed and returned."""
    summaries = {
        (kind, split): summarize([r for r in records if r["kind"] == kind and r["split"] == split], kind)
        for kind in kind_names
        for split in splits
    }
    auc, total = confidence_auc(records), totals(records)
    print_report(summaries, auc, total)
    by_split = {split: confidence_auc([r for r in records if r["split"] == split]) for split in splits}
    for split, split_auc in by_split.items():
        print(
            f"  {split} split: {split_auc['returned']} returned, {split_auc['misses']} misses, AUC of the "
            f"confidence {number(split_auc['confidence'], 0, 3)}"
        )
    return {
        "per_kind": [{"kind": kind, "split": split, **s} for (kind, split), s in summaries.items()],
        "confidence_auc": auc,
        "confidence_auc_by_split": by_split,
        "totals": total,
    }


def main() -> int:
    args = parse_arguments()
    if args.report:
        saved = json.loads(args.report.read_text())
        report(saved["scans"], saved["settings"]["kinds"], saved["settings"]["splits"])
        return 0
    if not kinds.synth.ICT.exists():
        print(f"ICT FaceKit data not found at {kinds.synth.ICT}", file=sys.stderr)
        return 2
    if "james" in args.kinds and not (james.JAMES / "james.obj").exists():
        print(f"james not found in {james.JAMES} (scripts/setup.sh downloads it): skipped", file=sys.stderr)
        args.kinds.remove("james")
    if any(k in args.kinds for k in ("upper_body", "full_body")) and not kinds.MAKEHUMAN.exists():
        print(f"{kinds.MAKEHUMAN} not found (scripts/setup.sh downloads it): body kinds skipped", file=sys.stderr)
        args.kinds = [k for k in args.kinds if k not in ("upper_body", "full_body")]
    splits = ["tune", "held"] if args.split == "both" else [args.split]
    tasks = [(kind, split, i, args.markers) for kind in args.kinds for split in splits for i in range(args.count)]
    digest = library_digest()
    print(f"{len(tasks)} scans: {', '.join(args.kinds)} x {args.count} x {', '.join(splits)}", file=sys.stderr)
    started = time.perf_counter()
    records = run_all(tasks, args.jobs)
    minutes = (time.perf_counter() - started) / 60
    summary = report(records, args.kinds, splits)
    if digest != library_digest():
        print("note: the fidmark module on disk changed during the run (this run used the first one)", file=sys.stderr)
    if args.json:
        saved = {
            "fidmark": fidmark.__version__,
            "fidmark_module_sha256": digest,
            "generator_version": kinds.GENERATOR_VERSION,
            "settings": {"kinds": args.kinds, "count": args.count, "splits": splits, "markers": args.markers},
            "wall_minutes": minutes,
            **summary,
            "scans": records,
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(saved, indent=1, default=plain))
    return 0


if __name__ == "__main__":
    sys.exit(main())
