"""Synthetic face scans with exact ground truth, for the accuracy benchmark.

An ICT FaceKit actor (neutral + random identity + a named expression, in cm) is resampled the
way a merged two-camera structured-light scan sees it, so fidmark never gets the ICT topology:

1. range grid: a vertical cylinder around the head from 6 cm below the chin to the top,
   1.2 mm between samples at the face; each sample is the outermost surface point on its
   horizontal ray (eyeballs included);
2. cameras: a sample stays only if one of two orthographic cameras sees it (a frontal one and
   one turned 30 degrees to a random side about the vertical axis, both 10 degrees below eye
   level): not hidden in its depth buffer and at most 75 degrees oblique. This leaves
   occlusion holes under the nose and chin, behind the ears and on the far side of the head;
3. meshing: grid cells become two triangles; triangles with an edge longer than 4 grid steps
   straddle a depth discontinuity and are dropped;
4. noise: Gaussian, 0.15 mm along each sample's ray;
5. defects: 4 floating hair-like islands above the upper border, 20 spikes near the border,
   2 punched holes, 1% of the triangles duplicated; holes and spikes keep 1 cm away from the
   landmarks so that what is scored is the placement, not a repair of the truth's surface;
6. pose: a uniformly random rotation, a unit change (mm, cm or m; the actor's size stays real)
   and a random translation.

The ground truth is the actor's 68 landmark vertices (`landmarks_multipie68` in meta.json,
ibug68 order) through the same pose: true surface points, which the resampled surface passes
within the noise wherever a camera saw them. The centroid for the % error is the mean of the
resampled vertices before defects. Everything is deterministic by (seed, actor, expression).

    python bench/accuracy/synth.py   # self-check: two scans, their counts, truth on surface
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import fidmark

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scan import Scan, distance_to_surface  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
ICT = REPO.parent / "shared" / "data" / "ict-facekit"

UP = np.array([0.0, 1.0, 0.0])  # ICT: Y up, face toward +Z
UNITS = {"mm": 10.0, "cm": 1.0, "m": 0.01}  # scan units per ICT centimetre

# ARKit blendshape weights of each expression at full intensity; a scan uses 50-100% of it.
EXPRESSIONS = {
    "mild_smile": {"mouthSmile_L": 0.5, "mouthSmile_R": 0.5},
    "jaw_open": {"jawOpen": 0.35},
    "brow_raise": {"browInnerUp_L": 0.7, "browInnerUp_R": 0.7, "browOuterUp_L": 0.6, "browOuterUp_R": 0.6},
    "neutral": {},
}


@dataclass(frozen=True)
class Scanner:
    """How the virtual scanner samples the actor (lengths in cm, the ICT unit)."""

    spacing: float = 0.12
    noise: float = 0.015
    side_view_degrees: float = 30.0
    pitch_degrees: float = -10.0  # both cameras sit a little below eye level, looking up
    max_view_angle_degrees: float = 75.0
    camera_pixel: float = 0.05
    visibility_tolerance: float = 0.2
    max_edge_steps: float = 4.0
    sweep_degrees: float = 110.0  # the grid spans this much either side of the face direction
    neck_below_chin: float = 6.0  # the grid ends this far below the lowest landmark


@dataclass(frozen=True)
class Defects:
    """The raw-scan defects injected into every synthetic scan."""

    islands: int = 4
    spikes: int = 20
    holes: int = 2
    duplicate_fraction: float = 0.01
    landmark_clearance: float = 1.0  # cm between a hole or spike and any landmark


@dataclass(frozen=True)
class FaceKit:
    """The ICT FaceKit morphable head: neutral mesh plus identity and expression offsets."""

    neutral: np.ndarray  # (V, 3) float64, cm
    triangles: np.ndarray  # (T, 3) int64
    identity: np.ndarray  # (100, V, 3)
    expression: np.ndarray  # (53, V, 3)
    expression_names: tuple[str, ...]
    landmarks: np.ndarray  # (68,) vertex indices, ibug68 order

    @classmethod
    def load(cls, folder: Path = ICT) -> FaceKit:
        meta = json.loads((folder / "meta.json").read_text())
        mesh = fidmark.load(folder / "neutral.obj")
        return cls(
            neutral=mesh.positions.astype(np.float64),
            triangles=mesh.triangles.astype(np.int64),
            identity=np.load(folder / "identity_modes.npy"),
            expression=np.load(folder / "expression_modes.npy"),
            expression_names=tuple(meta["expressions"]),
            landmarks=np.array(meta["landmarks_multipie68"]),
        )

    def actor(self, identity_coefficients: np.ndarray, expression_weights: dict[str, float]) -> np.ndarray:
        positions = self.neutral + np.tensordot(identity_coefficients, self.identity, axes=1)
        for name, weight in expression_weights.items():
            positions += weight * self.expression[self.expression_names.index(name)]
        return positions


def make_scan(
    kit: FaceKit,
    seed: int,
    actor: int,
    expression: str,
    scanner: Scanner = Scanner(),
    defects: Defects = Defects(),
    expressions: dict[str, dict[str, float]] = EXPRESSIONS,
    rng: np.random.Generator | None = None,
) -> Scan:
    """One synthetic raw scan of actor `actor` (its identity depends on seed and actor only)
    making `expression` (one of `expressions`), with its posed ground truth. `rng` draws the
    rest (intensity, side camera, unit, pose, noise, defects); by default it is seeded by
    (seed, actor, expression)."""
    identity_rng = np.random.default_rng([seed, actor])
    if rng is None:
        rng = np.random.default_rng([seed, actor, list(expressions).index(expression)])
    coefficients = identity_rng.normal(size=len(kit.identity))
    intensity = rng.uniform(0.5, 1.0)
    weights = {name: intensity * w for name, w in expressions[expression].items()}
    head = kit.actor(coefficients, weights)
    side = float(rng.choice([-1.0, 1.0]))
    unit = str(rng.choice(list(UNITS)))
    pose = random_pose(rng, UNITS[unit])
    truth = head[kit.landmarks]
    positions, triangles, rays, cameras = resample(head, kit.triangles, truth, side, scanner, rng)
    centroid = positions.mean(axis=0)
    truth_seen = seen_by_any(cameras, truth, vertex_normals(head, kit.triangles)[kit.landmarks], scanner)
    clean = fidmark.Mesh(positions, triangles).info()
    border_zone = near_border(triangles, len(positions), rings=3)

    positions, triangles = punch_holes(positions, triangles, truth, defects, rng)
    positions = add_spikes(positions, triangles, rays, truth, defects, rng)
    positions, triangles = add_islands(positions, triangles, rays, border_zone, defects.islands, rng)
    triangles = duplicate_triangles(triangles, defects.duplicate_fraction, rng)

    return Scan(
        name=f"actor{actor:02d}-{expression}-{unit}",
        positions=apply(pose, positions).astype(np.float32),
        triangles=triangles.astype(np.int32),
        truth=apply(pose, truth),
        centroid=apply(pose, centroid[None])[0],
        mm_per_unit=10.0 / UNITS[unit],
        details={
            "actor": actor,
            "expression": expression,
            "weights": weights,
            "unit": unit,
            "side_view_degrees": side * scanner.side_view_degrees,
            "clean_vertices": clean["vertices"],
            "clean_triangles": clean["triangles"],
            "clean_boundary_loops": clean["boundary_loops"],
            "truth_seen": truth_seen,
            "pose": pose,
        },
    )


def resample(head, triangles, landmarks, side: float, scanner: Scanner, rng):
    """The raw scan of a head (cm, Y up, face toward +Z) by the two cameras, the side one
    turned to `side` (+1 or -1), with its noise: positions, triangles, each vertex's ray and
    the cameras. The grid reaches `scanner.neck_below_chin` below the lowest landmark."""
    yaws = (0.0, side * scanner.side_view_degrees)
    views = [view_direction(yaw, scanner.pitch_degrees) for yaw in yaws]
    return resample_views(head, triangles, landmarks, views, scanner, rng)


def resample_views(head, triangles, landmarks, views: list[np.ndarray], scanner: Scanner, rng):
    """As `resample`, seen by a camera along each of the unit vectors `views` (from the head
    toward the camera): the same scanner with any number and placement of cameras."""
    cameras = [DepthCamera(view, head, triangles, scanner.camera_pixel) for view in views]
    bottom = landmarks[:, 1].min() - scanner.neck_below_chin
    grid = CylinderGrid.sample(head, triangles, scanner, bottom)
    seen = seen_by_any(cameras, grid.points, grid.normals, scanner)
    positions, triangles, rays = grid.mesh(grid.hit & seen, scanner.max_edge_steps * scanner.spacing)
    positions = positions + rng.normal(scale=scanner.noise, size=(len(positions), 1)) * rays
    return positions, triangles, rays, cameras


def view_direction(yaw_degrees: float, pitch_degrees: float = 0.0) -> np.ndarray:
    """Unit vector from the head toward a camera turned `yaw_degrees` about the vertical axis
    (positive: toward the actor's left) and raised `pitch_degrees` above the horizontal."""
    yaw, pitch = np.radians(yaw_degrees), np.radians(pitch_degrees)
    return np.array([np.sin(yaw) * np.cos(pitch), np.sin(pitch), np.cos(yaw) * np.cos(pitch)])


def face_normals(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    a, b, c = (positions[triangles[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)


def vertex_normals(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    a, b, c = (positions[triangles[:, k]] for k in range(3))
    weighted = np.cross(b - a, c - a)
    normals = np.zeros_like(positions)
    for k in range(3):
        np.add.at(normals, triangles[:, k], weighted)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)


def rasterize(
    uv: np.ndarray, depth: np.ndarray, triangles: np.ndarray, shape: tuple[int, int], chunk: int = 20_000
) -> tuple[np.ndarray, np.ndarray]:
    """Z-buffer of a triangle mesh on the integer cell centres of a (height, width) grid,
    `uv` being vertex coordinates in cells and the larger depth winning. Returns, per cell
    (flattened), the visible triangle (-1 where none) and its barycentric coordinates."""
    height, width = shape
    best_depth = np.full(height * width, -np.inf)
    best_triangle = np.full(height * width, -1)
    best_barycentric = np.zeros((height * width, 3))
    for start in range(0, len(triangles), chunk):
        ids = np.arange(start, min(start + chunk, len(triangles)))
        cell, tri, barycentric, d = covered_cells(uv, depth, triangles, ids, width, height)
        nearest = np.lexsort((-d, cell))
        first = np.ones(len(nearest), dtype=bool)
        first[1:] = cell[nearest[1:]] != cell[nearest[:-1]]
        nearest = nearest[first]
        better = nearest[d[nearest] > best_depth[cell[nearest]]]
        best_depth[cell[better]] = d[better]
        best_triangle[cell[better]] = tri[better]
        best_barycentric[cell[better]] = barycentric[better]
    return best_triangle, best_barycentric


def covered_cells(uv, depth, triangles, ids, width, height):
    """Every (cell, triangle) pair where a cell centre lies in one of the triangles `ids`:
    cell index, triangle, barycentric coordinates and interpolated depth, in flat arrays."""
    corners = uv[triangles[ids]]  # (n, 3, 2)
    lo = np.maximum(np.ceil(corners.min(axis=1)).astype(np.int64), 0)
    hi = np.minimum(np.floor(corners.max(axis=1)).astype(np.int64), [width - 1, height - 1])
    size = np.maximum(hi - lo + 1, 0)
    count = size[:, 0] * size[:, 1]
    owner = np.repeat(np.arange(len(ids)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    x = lo[owner, 0] + local % np.maximum(size[owner, 0], 1)
    y = lo[owner, 1] + local // np.maximum(size[owner, 0], 1)
    a, b, c = corners[owner, 0], corners[owner, 1], corners[owner, 2]
    ab, ac = b - a, c - a
    px, py = x - a[:, 0], y - a[:, 1]
    area = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        wb = (px * ac[:, 1] - py * ac[:, 0]) / area
        wc = (ab[:, 0] * py - ab[:, 1] * px) / area
    barycentric = np.stack([1.0 - wb - wc, wb, wc], axis=1)
    inside = (area != 0) & (barycentric >= 0).all(axis=1)
    tri = ids[owner[inside]]
    barycentric = barycentric[inside]
    d = (barycentric * depth[triangles[tri]]).sum(axis=1)
    return y[inside] * width + x[inside], tri, barycentric, d


class DepthCamera:
    """An orthographic camera's depth buffer of the head: what that camera sees."""

    def __init__(self, direction: np.ndarray, positions: np.ndarray, triangles: np.ndarray, pixel: float):
        self.direction = direction
        self.right = np.cross(UP, direction) / np.linalg.norm(np.cross(UP, direction))
        self.up = np.cross(direction, self.right)
        self.pixel = pixel
        image = self.image(positions)
        self.origin = image.min(axis=0) - pixel
        self.shape = tuple((np.ceil((image.max(axis=0) - self.origin) / pixel) + 2).astype(int)[::-1])
        depth = positions @ direction
        uv = (image - self.origin) / pixel
        # Back faces are never what a camera sees of a head: they are left out for speed.
        triangles = triangles[face_normals(positions, triangles) @ direction > 0]
        tri, barycentric = rasterize(uv, depth, triangles, self.shape)
        self.depth = np.where(tri >= 0, (barycentric * depth[triangles[np.maximum(tri, 0)]]).sum(axis=1), -np.inf)

    def image(self, points: np.ndarray) -> np.ndarray:
        return np.stack([points @ self.right, points @ self.up], axis=1)

    def sees(self, points: np.ndarray, normals: np.ndarray, scanner: Scanner) -> np.ndarray:
        """Which points (with their outward normals) this camera sees: facing it within the
        maximum view angle and not behind the surface its depth buffer holds there."""
        cell = np.rint((self.image(points) - self.origin) / self.pixel).astype(np.int64)
        cell = np.clip(cell, 0, np.array(self.shape[::-1]) - 1)
        front = self.depth[cell[:, 1] * self.shape[1] + cell[:, 0]]
        unhidden = points @ self.direction >= front - scanner.visibility_tolerance
        facing = normals @ self.direction >= np.cos(np.radians(scanner.max_view_angle_degrees))
        return unhidden & facing


def seen_by_any(cameras: list[DepthCamera], points, normals, scanner: Scanner) -> np.ndarray:
    return np.logical_or.reduce([camera.sees(points, normals, scanner) for camera in cameras])


@dataclass
class CylinderGrid:
    """Range samples on a vertical cylinder around the head: row = height, column = angle."""

    points: np.ndarray  # (H * W, 3) outermost surface point of each ray
    normals: np.ndarray  # (H * W, 3) its triangle's outward normal
    hit: np.ndarray  # (H * W,) whether the ray hit the head
    rays: np.ndarray  # (H * W, 3) unit horizontal ray direction
    width: int
    wrap: bool = False  # whether the last column joins the first (a grid all round the subject)

    @classmethod
    def sample(cls, positions: np.ndarray, triangles: np.ndarray, scanner: Scanner, bottom: float) -> CylinderGrid:
        """Samples the head from height `bottom` up to its top."""
        low, high = positions.min(axis=0), positions.max(axis=0)
        axis = (low + high) / 2
        low[1] = bottom
        x, z = positions[:, 0] - axis[0], positions[:, 2] - axis[2]
        theta, radius = np.arctan2(x, z), np.hypot(x, z)
        sweep = np.radians(scanner.sweep_degrees)
        # Columns are spaced to give `spacing` at the face's typical radius.
        face_radius = np.median(radius[np.abs(theta) < np.radians(60)])
        step = scanner.spacing / face_radius
        width = int(np.ceil(2 * sweep / step)) + 1
        height = int(np.ceil((high[1] - low[1]) / scanner.spacing)) + 1
        uv = np.stack([(theta + sweep) / step, (positions[:, 1] - low[1]) / scanner.spacing], axis=1)
        # Triangles across the seam behind the head would wrap around the whole grid.
        span = np.ptp(theta[triangles], axis=1)
        front = triangles[span < np.pi]
        tri, barycentric = rasterize(uv, radius, front, (height, width))
        hit = tri >= 0
        corners = positions[front[np.maximum(tri, 0)]]
        points = np.einsum("nk,nkd->nd", barycentric, corners)
        normals = face_normals(positions, front)[np.maximum(tri, 0)]
        angles = np.tile(np.arange(width) * step - sweep, height)
        rays = np.stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)], axis=1)
        return cls(points, normals, hit, rays, width)

    def mesh(self, keep: np.ndarray, max_edge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Triangulates the kept samples cell by cell (along the shorter diagonal), without
        triangles that have an edge longer than `max_edge`. Returns the used samples'
        positions, the triangles and each vertex's ray direction."""
        w = self.width
        rows = len(keep) // w
        cells = np.arange((rows - 1) * w).reshape(rows - 1, w)
        corner = (cells if self.wrap else cells[:, :-1]).ravel()
        v01 = corner - corner % w + (corner + 1) % w  # the next column, round the seam if wrapped
        v00, v10, v11 = corner, corner + w, v01 + w

        def length(i, j):
            d = np.linalg.norm(self.points[i] - self.points[j], axis=1)
            return np.where(keep[i] & keep[j], d, np.inf)

        main = length(v00, v11) <= length(v01, v10)
        candidates = np.concatenate(
            [
                np.where(main[:, None], np.stack([v00, v01, v11], 1), np.stack([v00, v01, v10], 1)),
                np.where(main[:, None], np.stack([v00, v11, v10], 1), np.stack([v01, v11, v10], 1)),
            ]
        )
        longest = np.max([length(candidates[:, k], candidates[:, (k + 1) % 3]) for k in range(3)], axis=0)
        triangles = candidates[longest <= max_edge]
        used, compact = np.unique(triangles, return_inverse=True)
        return self.points[used], compact.reshape(-1, 3), self.rays[used]


def edge_use(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The undirected edges (E, 2) of a triangle list and how many triangles use each."""
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    base = np.int64(edges.max()) + 1
    keys, uses = np.unique(edges[:, 0].astype(np.int64) * base + edges[:, 1], return_counts=True)
    return np.stack([keys // base, keys % base], axis=1), uses


def border_vertices(triangles: np.ndarray) -> np.ndarray:
    """The vertices on a boundary edge (outer border or hole)."""
    edges, uses = edge_use(triangles)
    return np.unique(edges[uses == 1])


def near_border(triangles: np.ndarray, vertex_count: int, rings: int) -> np.ndarray:
    """Vertices within `rings` triangle rings of a boundary edge."""
    near = np.zeros(vertex_count, dtype=bool)
    near[border_vertices(triangles)] = True
    for _ in range(rings):
        near[triangles[near[triangles].any(axis=1)]] = True
    return near


def clear_of(points: np.ndarray, landmarks: np.ndarray, distance: float) -> np.ndarray:
    clear = np.ones(len(points), dtype=bool)
    for landmark in landmarks:
        clear &= np.linalg.norm(points - landmark, axis=1) >= distance
    return clear


def punch_holes(positions, triangles, landmarks, defects: Defects, rng):
    """Removes every triangle touching a ball (radius 3-6 mm) around a few random interior
    vertices, which leaves their vertices unreferenced, as raw exports often do."""
    candidates = np.flatnonzero(
        ~near_border(triangles, len(positions), rings=10)
        & clear_of(positions, landmarks, defects.landmark_clearance + 0.6)
    )
    keep = np.ones(len(triangles), dtype=bool)
    for centre in rng.choice(candidates, size=defects.holes, replace=False):
        inside = np.linalg.norm(positions - positions[centre], axis=1) < rng.uniform(0.3, 0.6)
        keep &= ~inside[triangles].any(axis=1)
    return positions, triangles[keep]


def add_spikes(positions, triangles, rays, landmarks, defects: Defects, rng):
    """Pushes a few vertices within three rings of the border 5-15 mm along their ray, in or out."""
    candidates = np.flatnonzero(
        near_border(triangles, len(positions), rings=3) & clear_of(positions, landmarks, defects.landmark_clearance)
    )
    chosen = rng.choice(candidates, size=defects.spikes, replace=False)
    lengths = rng.uniform(0.5, 1.5, size=len(chosen)) * rng.choice([-1.0, 1.0], size=len(chosen))
    spiked = positions.copy()
    spiked[chosen] += lengths[:, None] * rays[chosen]
    return spiked


def add_islands(positions, triangles, rays, border_zone, count: int, rng, min_triangles: int = 8):
    """Floating hair-like clusters: copies of small surface patches (radius 2.5-4.5 mm) from
    the upper half of `border_zone` (vertices near the scan's border as resampled), lifted
    4-15 mm along their rays and roughened. Patches under `min_triangles` are passed over."""
    upper = np.flatnonzero(border_zone & (positions[:, 1] > np.median(positions[:, 1])))
    new_positions, new_triangles = [positions], [triangles]
    offset = len(positions)
    for seed_vertex in rng.permutation(upper):
        near = np.linalg.norm(positions - positions[seed_vertex], axis=1) < rng.uniform(0.25, 0.45)
        patch = triangles[near[triangles].all(axis=1)]
        if len(patch) < min_triangles:
            continue
        used, compact = np.unique(patch, return_inverse=True)
        lift = rng.uniform(0.4, 1.5) * rays[used] + rng.normal(scale=0.03, size=(len(used), 3))
        new_positions.append(positions[used] + lift)
        new_triangles.append(compact.reshape(-1, 3) + offset)
        offset += len(used)
        if len(new_triangles) > count:
            break
    return np.concatenate(new_positions), np.concatenate(new_triangles)


def duplicate_triangles(triangles, fraction: float, rng):
    """Appends copies of a random `fraction` of the triangles, corners rotated at random."""
    chosen = rng.choice(len(triangles), size=int(fraction * len(triangles)), replace=False)
    shift = rng.integers(0, 3, size=len(chosen))
    copies = np.stack([triangles[chosen, (shift + k) % 3] for k in range(3)], axis=1)
    return np.concatenate([triangles, copies])


def random_rotation(rng) -> np.ndarray:
    """Uniform over SO(3): a normalised Gaussian quaternion."""
    x, y, z, w = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_pose(rng, units_per_cm: float) -> np.ndarray:
    """4x4 matrix from ICT centimetres to the scan: rotation, unit change, translation up
    to half a metre along each axis."""
    pose = np.eye(4)
    pose[:3, :3] = units_per_cm * random_rotation(rng)
    pose[:3, 3] = rng.uniform(-50.0, 50.0, size=3) * units_per_cm
    return pose


def apply(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ pose[:3, :3].T + pose[:3, 3]


def self_check() -> None:
    """Two scans: their counts and holes, and the truth on the resampled surface wherever a
    camera saw it: within 1 mm for 95% of the points, and within two grid steps for all (the
    1.2 mm grid cuts across the creases of the lip line and the eye corners)."""
    kit = FaceKit.load()
    gaps = []
    for actor, expression in ((0, "mild_smile"), (1, "jaw_open")):
        scan = make_scan(kit, seed=0, actor=actor, expression=expression)
        info = fidmark.Mesh(scan.positions, scan.triangles).info()
        to_cm = np.linalg.inv(scan.details["pose"])
        seen = scan.details["truth_seen"]
        gaps_mm = 10.0 * distance_to_surface(
            apply(to_cm, scan.truth[seen]), apply(to_cm, scan.positions.astype(np.float64)), scan.triangles
        )
        gaps.append(gaps_mm)
        print(
            f"{scan.name}: {scan.details['clean_vertices']} vertices, {scan.details['clean_triangles']} "
            f"triangles, {scan.details['clean_boundary_loops']} boundary loops as resampled; with the "
            f"defects {info['vertices']} vertices, {info['triangles']} triangles, {info['components']} "
            f"components, {info['non_manifold_edges']} non-manifold edges; {seen.sum()}/68 landmarks seen, "
            f"off the surface by median {np.median(gaps_mm):.2f} mm, max {gaps_mm.max():.2f} mm "
            f"(ibug {np.flatnonzero(seen)[gaps_mm.argmax()]})"
        )
    gaps = np.concatenate(gaps)
    assert np.percentile(gaps, 95) <= 1.0 and gaps.max() <= 2.4, "seen landmarks are off the resampled surface"
    print(f"ok: 95% of the seen landmarks within {np.percentile(gaps, 95):.2f} mm of the surface")


if __name__ == "__main__":
    self_check()
