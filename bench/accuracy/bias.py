"""Where the accuracy benchmark's error comes from: bias or scatter, detection or definition.

run.py says how far each estimated point is from the truth. This says why, in two reports:

- **Synthetic scans** (`--actors`, `--expressions`): per headline point, and per fiducial
  against the true point it stands for, the mean error vector (the bias: the same offset
  on every face, a rule that finds something else than the truth's convention) and the
  spread about it (the scatter: noise, identity, expression), in the template's axes (mm; x
  toward the actor's left, y back, z up) through each scan's own alignment. Per expression.
- **The template scanned by the benchmark's own virtual scanner** (`--self N`): N noisy
  scans of the neutral template (no defects, no pose), estimated, and every fiducial found
  compared with the template's own. A rule that cannot find the template's point on a scan
  of the template disagrees with the definition the template's fiducials were placed by,
  and the marker warp then carries that disagreement onto every scan.

    .venv/bin/python bench/accuracy/bias.py [--actors 10] [--expressions 3] [--self 4]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import fidmark

sys.path.insert(0, str(Path(__file__).resolve().parent))
import synth  # noqa: E402
from run import WELL_DEFINED, ibug_positions  # noqa: E402

# The fiducials that stand for an ibug68 point (the alae are not the alar bases 31/35, but
# their error shows how far off the bases' warp starts).
FIDUCIAL_TRUTH = {
    "ex_R": 36, "en_R": 39, "en_L": 42, "ex_L": 45, "prn": 30, "sn": 33,
    "ch_R": 48, "ch_L": 54, "al_R": 31, "al_L": 35,
}


def to_template_mm(transform: dict):
    """The scan -> template similarity of an estimate, as a function onto template mm."""
    matrix = np.array(transform["scan_to_template"])
    return lambda p: (np.asarray(p, float) @ matrix[:3, :3].T + matrix[:3, 3]) * 1000.0


def synthetic_errors(actors: int, expressions: int, seed: int) -> list[dict]:
    """Per scan: its expression, the ibug68 errors and the fiducial errors (template mm)."""
    kit = synth.FaceKit.load()
    rows = []
    for actor in range(actors):
        for expression in list(synth.EXPRESSIONS)[:expressions]:
            scan = synth.make_scan(kit, seed, actor, expression)
            try:
                result = fidmark.estimate(scan.positions, scan.triangles, markers="ibug68")
            except fidmark.FidmarkError as error:
                print(f"  {scan.name}: FAILED: {error}", file=sys.stderr)
                continue
            to_template = to_template_mm(result.transform)
            truth = to_template(scan.truth)
            found = found_fiducials(result, to_template)
            rows.append(
                {
                    "expression": expression,
                    "ibug": to_template(ibug_positions(result.markers)) - truth,
                    "fiducials": {n: found[n] - truth[i] for n, i in FIDUCIAL_TRUTH.items() if n in found},
                }
            )
            print(f"  {scan.name}", file=sys.stderr, flush=True)
    return rows


def found_fiducials(result, to_template) -> dict:
    positions = to_template(result.fiducials.positions)
    return {
        name: p
        for name, p, confidence in zip(result.fiducials.names, positions, result.fiducials.confidence)
        if confidence > 0
    }


def template_self_errors(scans: int) -> dict:
    """Fiducial name -> (scans, 3) found minus the template's own, template mm."""
    template = fidmark.Template.builtin()
    head = to_scanner(template.mesh.positions)
    triangles = np.asarray(template.mesh.triangles).astype(np.int64)
    own = {f["name"]: np.array(f["position"]) * 1000.0 for f in template.fiducials}
    ibug = next(s for s in template.marker_sets if s["name"] == "ibug68")["markers"]
    landmarks = to_scanner([m["position"] for m in ibug])
    errors: dict = {}
    for seed in range(scans):
        rng = np.random.default_rng([seed, 1])
        side = 1.0 if seed % 2 == 0 else -1.0
        scanned, faces, _, _ = synth.resample(head, triangles, landmarks, side, synth.Scanner(), rng)
        result = fidmark.estimate(scanned.astype(np.float32), faces.astype(np.int32), markers="ibug68")
        for name, p in found_fiducials(result, scanner_to_template_mm).items():
            errors.setdefault(name, []).append(p - own[name])
        print(f"  template scan {seed}", file=sys.stderr, flush=True)
    return {name: np.array(e) for name, e in errors.items()}


# Template space (m, Z up, face toward -Y) and the virtual scanner's (cm, Y up, face toward +Z).
def to_scanner(points) -> np.ndarray:
    p = np.asarray(points, float)
    return np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1) * 100.0


def scanner_to_template_mm(points) -> np.ndarray:
    q = np.asarray(points, float)
    return np.stack([q[:, 0], -q[:, 2], q[:, 1]], axis=1) * 10.0


def bias_row(label: str, errors: np.ndarray) -> str:
    """Mean |error|, the bias vector and the scatter about it, of (n, 3) errors."""
    bias = errors.mean(axis=0)
    scatter = np.sqrt(((errors - bias) ** 2).sum(axis=1).mean())
    return (
        f"  {label:10s} n={len(errors):3d}  mean {np.linalg.norm(errors, axis=1).mean():5.2f}  "
        f"bias {np.linalg.norm(bias):5.2f} ({bias[0]:+5.2f} {bias[1]:+5.2f} {bias[2]:+5.2f})  scatter {scatter:5.2f}"
    )


def print_synthetic(rows: list[dict]) -> None:
    groups = {"all": rows}
    expressions = list(dict.fromkeys(r["expression"] for r in rows))
    for expression in expressions if len(expressions) > 1 else []:
        groups[expression] = [r for r in rows if r["expression"] == expression]
    for label, group in groups.items():
        print(f"\nsynthetic, {label}: {len(group)} scans (mm, template axes: x left, y back, z up)")
        for point in WELL_DEFINED:
            print(bias_row(f"ibug {point}", np.array([r["ibug"][point] for r in group])))
        for name, point in FIDUCIAL_TRUTH.items():
            errors = [r["fiducials"][name] for r in group if name in r["fiducials"]]
            if errors:
                print(bias_row(f"{name}->{point}", np.array(errors)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--actors", type=int, default=10)
    parser.add_argument("--expressions", type=int, default=3, choices=range(0, len(synth.EXPRESSIONS) + 1))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--self", type=int, default=4, dest="self_scans", help="scans of the template (0: none)")
    args = parser.parse_args()
    if args.actors and args.expressions:
        print_synthetic(synthetic_errors(args.actors, args.expressions, args.seed))
    if args.self_scans:
        print(f"\nthe template scanned {args.self_scans} times: found minus the template's own fiducial (mm)")
        for name, errors in template_self_errors(args.self_scans).items():
            print(bias_row(name, errors))
    return 0


if __name__ == "__main__":
    sys.exit(main())
