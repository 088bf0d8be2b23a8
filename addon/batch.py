"""Headless: estimate the markers of many scans, writing a .blend and a JSON file for each.

    blender --background --command fidmark SCAN... --out DIR [options]
    python -m addon SCAN... --out DIR [options]    (with the bpy module, from the repository root)

Each scan (OBJ or PLY, any units and orientation) is read by fidmark into a fresh empty scene
as a mesh object named after the file; its markers are estimated and placed as the sidebar
button does; then DIR/<name>.blend and DIR/<name>.json (fidmark's estimate, in the scan's own
coordinates, plus the scan's path and the .blend's SHA-256 digest) are written. Progress goes to stdout, failures to stderr,
and a summary ends the run. Exit status: 0 when every scan worked, 1 when any failed, 2 for
bad arguments (a template that cannot be read or lacks the marker set among them). A failing
scan does not stop the others.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
import sys
import time
from pathlib import Path

import bpy

import fidmark

from . import estimation, templates, transfer

OUTPUT_CHOICES = {"empties": "EMPTIES", "vertex_groups": "VERTEX_GROUPS", "both": "BOTH"}


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="blender --background --command fidmark",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("scans", nargs="+", type=Path, metavar="SCAN", help="OBJ or PLY files")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--template", default="", help="template file (default: built-in)")
    parser.add_argument("--markers", default="mocap", help="marker set (default: mocap)")
    parser.add_argument("--output", choices=OUTPUT_CHOICES, default="both",
                        help="empties, vertex groups or both (default: both)")
    parser.add_argument("--no-clean", action="store_true", help="skip fidmark's scan cleanup")
    parser.add_argument("--no-surface-fit", action="store_true",
                        help="place markers by the fiducial points alone, without fitting the "
                             "template to the scan's surface between them")
    parser.add_argument("--keep-clean-copy", action="store_true",
                        help="also keep the cleaned scan as an object in the .blend")
    parser.add_argument("--marker-size", type=float, default=estimation.Options.marker_size,
                        help="empty display size, metres on the face (default: %(default)s)")
    parser.add_argument("--falloff", type=float, default=0.0,
                        help="vertex-group falloff radius, metres on the face (default: 0)")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out}: it exists and is not a folder")
    stems = [scan.stem for scan in args.scans]
    repeated = sorted({stem for stem in stems if stems.count(stem) > 1})
    if repeated:
        parser.error(f"scans with the same name would overwrite each other's output: "
                     f"{', '.join(repeated)}")
    # A bad template or marker set would fail every scan the same way: it is a bad argument,
    # said once before any scan is read.
    try:
        templates.marker_set(templates.load_template(args.template), args.markers)
    except fidmark.FidmarkError as error:
        parser.error(str(error))
    return args


def options_from_args(args: argparse.Namespace) -> estimation.Options:
    return estimation.Options(
        template=args.template,
        marker_set=args.markers,
        output=OUTPUT_CHOICES[args.output],
        clean=not args.no_clean,
        surface_fit=not args.no_surface_fit,
        keep_clean_copy=args.keep_clean_copy,
        marker_size=args.marker_size,
        falloff_radius=args.falloff,
    )


def scan_into_empty_scene(path: Path, mesh: fidmark.Mesh) -> bpy.types.Object:
    """A fresh empty file with the scan as its only object, active and selected."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scan = bpy.data.objects.new(path.stem, transfer.to_blender(mesh, path.stem))
    bpy.context.scene.collection.objects.link(scan)
    bpy.context.view_layer.objects.active = scan
    scan.select_set(True)
    return scan


def print_stage(stage: str, fraction: float) -> None:
    print(f"    {fraction:4.0%}  {stage}", flush=True)


def process(path: Path, out: Path, options: estimation.Options) -> estimation.Summary:
    """One scan from file to DIR/<name>.blend and DIR/<name>.json."""
    mesh = fidmark.load(path)
    scan = scan_into_empty_scene(path, mesh)
    estimate = estimation.estimate_mesh(mesh, options, progress=print_stage)
    summary = estimation.apply_estimate(bpy.context.view_layer, scan, estimate, options)
    blend, report_path = (writable_target(out / f"{path.stem}{suffix}")
                          for suffix in (".blend", ".json"))
    # Blender saves through a temporary file too, so a batch stopped at any point leaves each
    # scan's outputs whole or absent, never cut short. The JSON, written last, names the
    # .blend's digest: a run stopped between the two leaves a new .blend beside the old JSON,
    # and the digest then says they are not of one run.
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), check_existing=False)
    report = {"scan": str(path), "blend": {"file": blend.name, "sha256": sha256_of(blend)},
              **json.loads(estimate.to_json())}
    write_text_atomically(report_path, json.dumps(report, indent=2) + "\n")
    return summary


def writable_target(path: Path) -> Path:
    """Where a write to `path` lands: the file a symbolic link there points to (the link is
    kept), or `path`; refused (OSError) when what is there is not a regular file."""
    target = Path(os.path.realpath(path))
    if target.exists() and not target.is_file():
        raise OSError(f"cannot write {path}: it exists and is not a regular file (a folder, a "
                      f"device or a pipe); give the path of a file")
    return target


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_text_atomically(path: Path, text: str) -> None:
    """Writes `text` to a hidden file beside `path` and renames it over `path`: an
    interrupted write leaves the previous file (or none), not half of the new one. The
    hidden file is named with the process id, and those of processes that no longer run (a
    killed batch) are removed first."""
    remove_stale_partials(path)
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        with partial.open("w") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def remove_stale_partials(path: Path) -> None:
    for partial in path.parent.glob(f".{glob.escape(path.name)}.*.partial"):
        pid = partial.name[len(path.name) + 2:-len(".partial")]
        if pid.isdigit() and int(pid) != os.getpid() and not may_be_writing(int(pid), partial):
            partial.unlink(missing_ok=True)


STALE_AFTER_SECONDS = 24 * 60 * 60


def may_be_writing(pid: int, partial: Path) -> bool:
    """Whether process `pid` may still be writing `partial`: on POSIX, whether it runs;
    elsewhere (where os.kill would end the process), whether the file changed in a day."""
    if os.name != "posix":
        try:
            return time.time() - partial.stat().st_mtime < STALE_AFTER_SECONDS
        except OSError:
            return True
    try:
        os.kill(pid, 0)  # signal 0 only asks whether the process exists
    except ProcessLookupError:
        return False
    except (OverflowError, OSError):
        return pid <= 2**22  # another user's process; a pid past Linux's limit runs nowhere
    return True


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    options = options_from_args(args)
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    failures: list[str] = []
    partial: list[str] = []  # scans with markers off the scan, and which
    warned: list[str] = []  # scans with a warning (another piece that may be a face)
    for number, path in enumerate(args.scans, start=1):
        path = path.resolve()
        print(f"[{number}/{len(args.scans)}] {path}", flush=True)
        started = time.perf_counter()
        try:
            summary = process(path, out, options)
        except (fidmark.FidmarkError, OSError, RuntimeError) as error:
            failures.append(failure_line(path, error))
            print(f"  failed: {error}", file=sys.stderr, flush=True)
            continue
        print(f"  {summary.message()}, {time.perf_counter() - started:.1f} s", flush=True)
        if summary.off_scan:
            partial.append(f"{path.name}: {len(summary.off_scan)} off the scan ({', '.join(summary.off_scan)})")
        for warning in summary.warnings:
            print(f"  warning: {warning}", flush=True)
            warned.append(f"{path.name}: {warning}")
    done = len(args.scans) - len(failures)
    print(f"fidmark: {done} of {len(args.scans)} scans done, written to {out}")
    for line in partial:
        print(f"  markers {line}")
    for line in warned:
        print(f"  warning: {line}")
    for line in failures:
        print(f"  failed: {line}", file=sys.stderr)
    return 1 if failures else 0


def failure_line(path: Path, error: Exception) -> str:
    """The error, saying which scan it is about (fidmark's file errors already do)."""
    reason = str(error)
    return reason if str(path) in reason else f"{path}: {reason}"


def command(argv: list[str]) -> int:
    """``main`` for ``bpy.utils.register_cli_command``: argparse's exits become return codes."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 2)
