"""What the suite times: each pipeline stage by fidmark and by the peer a user would otherwise
assemble, on the files of one scan folder (scans.py). Reading the files is never timed.

Every measure takes (folder, runs, budget_seconds) and returns a Measured: the seconds of each
timed run plus what the run produced, for the report. The peers' libraries are imported inside
their own measure, so a worker process holds only the library it times (its peak RSS is then
that tool's).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import benchpath
import fidmark
from scans import ScanInfo

# Registration: the template is the ICT neutral head with its face region (bench_align.py).
TEMPLATE_REGION = "face"
# Curvature neighbourhoods: fidmark fits the 2-ring; libigl gets the same 2-ring, trimesh a
# ball of about two edge lengths.
IGL_RING = 2
TRIMESH_RADIUS_EDGES = 2.0
# trimesh is timed in this many slices of the vertices, so that a run over budget stops.
TRIMESH_SLICES = 20


@dataclass
class Measured:
    times: list[float]  # seconds per timed run; empty when skipped
    details: dict = field(default_factory=dict)
    skipped: str | None = None


# --- cleanup: fidmark.clean against PyMeshLab, exactly as bench/cleanup/bench_clean.py ----


def cleanup_fidmark(folder: Path, runs: int, budget: float) -> Measured:
    import bench_clean

    times, report = bench_clean.time_fidmark(folder / "raw.ply", runs)
    return Measured(times, {"vertices": report["output_vertices"], "triangles": report["output_triangles"],
                            "holes_filled": report["holes"]["filled"]})


def cleanup_pymeshlab(folder: Path, runs: int, budget: float) -> Measured:
    import bench_clean

    times, (vertices, faces) = bench_clean.time_pymeshlab(folder / "raw.ply", runs)
    return Measured(times, {"vertices": vertices, "triangles": faces})


# --- registration: fidmark.align against Open3D FPFH + RANSAC + ICP (bench_align.py) -------


def ict_template():
    import json

    neutral = fidmark.load(benchpath.ICT / "neutral.obj")
    start, end = json.loads((benchpath.ICT / "meta.json").read_text())["regions"][TEMPLATE_REGION]
    return neutral, np.arange(start, end + 1)


def registration_fidmark(folder: Path, runs: int, budget: float) -> Measured:
    scan = fidmark.load(folder / "clean.ply").positions
    neutral, region = ict_template()
    times, result = [], None
    for _ in range(runs):
        started = time.perf_counter()
        result = fidmark.align(scan, neutral, region=region)
        times.append(time.perf_counter() - started)
    return Measured(times, {"scan_to_template": result["scan_to_template"].tolist(), "success": result["success"]})


def open3d_voxel(template_face: np.ndarray) -> float:
    """bench_align.py's voxel: 4% of the template face's RMS radius (about 3 mm). The scan is
    down-sampled to it whatever its resolution, as Open3D's registration tutorial does; that
    keeps FPFH and RANSAC affordable at 2M triangles, and is what a user would do."""
    radius = np.sqrt(((template_face - template_face.mean(0)) ** 2).sum(1).mean())
    return 0.02 * radius * 2


def registration_open3d(folder: Path, runs: int, budget: float) -> Measured:
    import bench_align

    info = ScanInfo.read(folder)
    # Open3D estimates no scale: it is handed the scan in the template's centimetres.
    scan = fidmark.load(folder / "clean.ply").positions.astype(np.float64) / info.units_per_cm
    neutral, region = ict_template()
    template = neutral.positions.astype(np.float64)
    voxel = open3d_voxel(template[region])
    times, transform = [], None
    for _ in range(runs):
        started = time.perf_counter()
        transform = bench_align.open3d_register(scan, template, voxel=voxel)
        times.append(time.perf_counter() - started)
    # Back to a scan -> template transform in the scan's own units, like fidmark's.
    to_centimetres = np.diag([1 / info.units_per_cm] * 3 + [1.0])
    return Measured(times, {"scan_to_template": (transform @ to_centimetres).tolist(), "voxel_cm": voxel})


# --- curvature: fidmark.curvature against libigl and trimesh -------------------------------


def curvature_fidmark(folder: Path, runs: int, budget: float) -> Measured:
    mesh = fidmark.load(folder / "clean.ply")
    times, result = [], None
    for _ in range(runs):
        started = time.perf_counter()
        result = fidmark.curvature(mesh)
        times.append(time.perf_counter() - started)
    np.save(folder / "mean-fidmark.npy", np.where(result["fitted"], result["mean"], np.nan))
    return Measured(times, {"fitted": int(result["fitted"].sum())})


def curvature_libigl(folder: Path, runs: int, budget: float) -> Measured:
    """libigl's principal_curvature: quadric fitting (Panozzo et al.) on the 2-ring."""
    import igl

    mesh = fidmark.load(folder / "clean.ply")
    vertices = mesh.positions.astype(np.float64)
    faces = mesh.triangles.astype(np.int64)
    times, result = [], None
    for _ in range(runs):
        started = time.perf_counter()
        result = igl.principal_curvature(vertices, faces, IGL_RING, True)
        times.append(time.perf_counter() - started)
    _, _, k_max, k_min, bad = result
    mean = 0.5 * (k_max + k_min)
    mean[np.asarray(bad, dtype=np.int64)] = np.nan
    np.save(folder / "mean-libigl.npy", mean)
    return Measured(times, {"bad_vertices": len(bad)})


def curvature_trimesh(folder: Path, runs: int, budget: float) -> Measured:
    """trimesh's discrete mean and Gaussian curvature measures (Cohen-Steiner and Morvan) at
    every vertex, in a ball of about two edge lengths. A fresh Trimesh per run: its caches
    (face adjacency, k-d tree, R-tree) are part of what the call costs a user."""
    import trimesh

    info = ScanInfo.read(folder)
    mesh = fidmark.load(folder / "clean.ply")
    vertices = mesh.positions.astype(np.float64)
    faces = mesh.triangles.astype(np.int64)
    radius = TRIMESH_RADIUS_EDGES * info.clean_mean_edge
    slices = np.array_split(np.arange(len(vertices)), TRIMESH_SLICES)
    times = []
    for _ in range(runs):
        shape = trimesh.Trimesh(vertices, faces, process=False)
        started = time.perf_counter()
        for done, part in enumerate(slices, start=1):
            trimesh.curvature.discrete_mean_curvature_measure(shape, vertices[part], radius)
            trimesh.curvature.discrete_gaussian_curvature_measure(shape, vertices[part], radius)
            elapsed = time.perf_counter() - started
            if elapsed > budget and done < len(slices):
                projected = elapsed * len(slices) / done
                return Measured(times, {"radius": radius, "projected_seconds": projected},
                                skipped=f"over budget: {budget:.0f} s, about {projected:.0f} s projected")
        times.append(time.perf_counter() - started)
    return Measured(times, {"radius": radius})


# --- the whole estimate (no peer does the whole job) ---------------------------------------

ESTIMATE_STAGES = ("cleanup", "align", "curvature", "fiducials", "markers")


def estimate_fidmark(folder: Path, runs: int, budget: float) -> Measured:
    mesh = fidmark.load(folder / "raw.ply")
    times, stages = [], {stage: [] for stage in ESTIMATE_STAGES}
    for _ in range(runs):
        started = time.perf_counter()
        result = fidmark.estimate(mesh, markers="mocap")
        times.append(time.perf_counter() - started)
        for stage in ESTIMATE_STAGES:
            stages[stage].append(result.timings_ms[stage] / 1e3)
    return Measured(times, {"stage_seconds": stages})


# (stage, tool) -> measure, in the order the suite runs and prints them. The first tool of
# each stage is fidmark; the others are its peers.
MEASURES = {
    ("cleanup", "fidmark"): cleanup_fidmark,
    ("cleanup", "PyMeshLab"): cleanup_pymeshlab,
    ("registration", "fidmark"): registration_fidmark,
    ("registration", "Open3D"): registration_open3d,
    ("curvature", "fidmark"): curvature_fidmark,
    ("curvature", "libigl"): curvature_libigl,
    ("curvature", "trimesh"): curvature_trimesh,
    ("estimate", "fidmark"): estimate_fidmark,
}
