"""Alignment benchmark: fidmark.align against Open3D's global registration (FPFH + RANSAC)
followed by its ICP, on the same scans from the same random poses, in one run.

A scan is a random ICT FaceKit actor's face region (../shared/data/ict-facekit), subdivided
twice and cut down to 100k random vertices, in a uniformly random rotation, scale 1e-3..1e3 and translation. The
template is the ICT neutral head. Success means within 2 degrees and 1% of the pose that
fidmark finds for the same scan unposed (the reference); each method's time is its whole call
from arrays to transform (fidmark: building the template's k-d tree included).

    python bench/align/bench_align.py [--poses 20]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import open3d as o3d

import fidmark

ICT = Path(__file__).resolve().parents[3] / "shared" / "data" / "ict-facekit"


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def subdivide(positions: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Splits every triangle in four at its edge midpoints (vectorised)."""
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    keys = np.sort(edges, axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    mid = len(positions) + inverse.reshape(3, -1).T
    positions = np.concatenate([positions, positions[unique].mean(axis=1)])
    a, b, c = triangles.T
    ab, bc, ca = mid.T
    faces = np.concatenate(
        [np.stack(f, 1) for f in ([a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca])]
    )
    return positions, faces


def actor_face(neutral, rng, face_range, identity, expression) -> np.ndarray:
    points = neutral.positions.astype(np.float64)
    points = points + np.tensordot(rng.normal(size=len(identity)), identity, axes=1)
    chosen = rng.choice(len(expression), size=3, replace=False)
    points = points + np.tensordot(rng.uniform(size=3), expression[chosen], axes=1)
    # The face region's triangles, subdivided twice: about 100k vertices.
    tri = neutral.triangles
    start, end = face_range
    keep = np.all((tri >= start) & (tri <= end), axis=1)
    used = np.unique(tri[keep])
    remap = np.full(len(points), -1)
    remap[used] = np.arange(len(used))
    positions, faces = points[used], remap[tri[keep]]
    for _ in range(2):
        positions, faces = subdivide(positions, faces)
    # Twice subdivided the face has ~148k vertices; a random 100k of them is the scan.
    return positions[rng.choice(len(positions), size=100_000, replace=False)]


def open3d_register(scan: np.ndarray, template: np.ndarray, voxel: float) -> np.ndarray:
    """Open3D's documented global registration recipe: voxel down-sampling, normals, FPFH,
    RANSAC on feature matches, then point-to-plane ICP. Open3D does not estimate scale, so it
    gets the scan pre-scaled to the template's RMS radius (a help fidmark does not need)."""
    def prepare(points):
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        cloud = cloud.voxel_down_sample(voxel)
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=voxel * 2, max_nn=30))
        fpfh = o3d.pipelines.registration.compute_fpfh_feature(
            cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=voxel * 5, max_nn=100)
        )
        return cloud, fpfh

    source, source_fpfh = prepare(scan)
    target, target_fpfh = prepare(template)
    reg = o3d.pipelines.registration
    ransac = reg.registration_ransac_based_on_feature_matching(
        source, target, source_fpfh, target_fpfh, True, voxel * 1.5,
        reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(voxel * 1.5)],
        reg.RANSACConvergenceCriteria(100000, 0.999),
    )
    icp = reg.registration_icp(
        source, target, voxel * 0.8, ransac.transformation, reg.TransformationEstimationPointToPlane()
    )
    return np.asarray(icp.transformation)


def rotation_error_degrees(a: np.ndarray, b: np.ndarray) -> float:
    r = a @ b.T
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))


def split(m: np.ndarray) -> tuple[np.ndarray, float]:
    linear = m[:3, :3]
    scale = float(np.cbrt(np.linalg.det(linear)))
    return linear / scale, scale


def write_points(path: Path, points: np.ndarray) -> None:
    """Binary little-endian PLY of the points in single precision (what the alignment reads),
    with one triangle on the first three, since a mesh file needs a face to be read."""
    path.parent.mkdir(parents=True, exist_ok=True)
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    )
    face = np.uint8(3).tobytes() + np.arange(3, dtype="<i4").tobytes()
    path.write_bytes(header.encode() + points.astype("<f4").tobytes() + face)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=20)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument(
        "--write",
        type=Path,
        metavar="DIR",
        help="also write each posed scan there as PLY points (for `profile_align ict:FILE`)",
    )
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    neutral = fidmark.load(ICT / "neutral.obj")
    meta = json.loads((ICT / "meta.json").read_text())
    face_range = meta["regions"]["face"]
    region = np.arange(face_range[0], face_range[1] + 1)
    identity = np.load(ICT / "identity_modes.npy")
    expression = np.load(ICT / "expression_modes.npy")
    template = neutral.positions.astype(np.float64)
    template_face = template[region]
    radius = np.sqrt(((template_face - template_face.mean(0)) ** 2).sum(1).mean())

    rows = {"fidmark": [], "open3d": []}
    for i in range(args.poses):
        face = actor_face(neutral, rng, face_range, identity, expression)
        reference = fidmark.align(face, neutral, region=region)["scan_to_template"]
        rotation, scale = random_rotation(rng), 10 ** rng.uniform(-3, 3)
        shift = rng.uniform(-100, 100, size=3) * scale
        scan = (face @ rotation.T) * scale + shift
        if args.write:
            write_points(args.write / f"pose{i:03d}.ply", scan)
        # Expected scan -> template: the reference after undoing the pose.
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rotation * scale, shift
        expected = reference @ np.linalg.inv(pose)
        expected_rotation, expected_scale = split(expected)

        start = time.perf_counter()
        result = fidmark.align(scan, neutral, region=region)
        fidmark_time = time.perf_counter() - start
        found_rotation, found_scale = split(result["scan_to_template"])
        ok = rotation_error_degrees(found_rotation, expected_rotation) <= 2 and abs(found_scale / expected_scale - 1) <= 0.01
        rows["fidmark"].append((ok, fidmark_time, result["success"]))

        # Open3D gets the scan at the template's size (it has no scale) and the same pose.
        prescale = radius / np.sqrt(((scan - scan.mean(0)) ** 2).sum(1).mean())
        start = time.perf_counter()
        m = open3d_register(scan * prescale, template, voxel=0.02 * radius * 2)
        open3d_time = time.perf_counter() - start
        o3d_rotation, _ = split(m)
        ok3d = rotation_error_degrees(o3d_rotation, expected_rotation) <= 2
        rows["open3d"].append((ok3d, open3d_time, None))
        print(
            f"pose {i:3d}: fidmark {'ok  ' if ok else 'MISS'} {1000 * fidmark_time:7.1f} ms "
            f"(success={result['success']}, {len(scan)} vertices)   "
            f"open3d {'ok  ' if ok3d else 'MISS'} {1000 * open3d_time:7.1f} ms",
            flush=True,
        )

    def summary(name):
        r = rows[name]
        return sum(ok for ok, _, _ in r), statistics.median(t for _, t, _ in r)

    (f_ok, f_t), (o_ok, o_t) = summary("fidmark"), summary("open3d")
    print(f"\n{args.poses} poses, ~{len(scan)}-vertex scans")
    print(f"fidmark.align            : {f_ok}/{args.poses} within 2 deg and 1%, median {1000 * f_t:.1f} ms")
    print(f"open3d FPFH+RANSAC+ICP   : {o_ok}/{args.poses} within 2 deg (scale given), median {1000 * o_t:.1f} ms")
    print(f"time ratio open3d/fidmark: {o_t / f_t:.2f}")


if __name__ == "__main__":
    main()
