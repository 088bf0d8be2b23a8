"""Scans of every kind a user brings, with exact ground truth, for the accuracy benchmark.

synth.py makes one kind of scan: a merged two-camera structured-light scan of an ICT FaceKit
actor. Users bring others, and each kind here is a generator `(kit, seed, index) -> Scan`,
deterministic by (kind, seed, index). Within a kind the scanner varies as well as the actor
(spacing, noise, camera pitch, number and placement of cameras, defect counts), and every scan
gets a uniformly random pose and unit (mm, cm or m) as synth does. The actor's identity
depends on (seed, index) only, as in synth, so index i is the same person in every kind.

The truth is exact: the actor's 68 ICT landmark vertices (james: its annotations) through the
same pose as the scan. `details` records what was varied, and `truth_seen` (which true points
a camera saw) where it is cheap.

    python bench/accuracy/kinds.py [kind ...]   # self-check: a scan of each kind, its size and time
"""

from __future__ import annotations

import sys
import time
import zlib
from pathlib import Path

import numpy as np

import fidmark

sys.path.insert(0, str(Path(__file__).resolve().parent))
import synth  # noqa: E402
from scan import Scan  # noqa: E402
from synth import (  # noqa: E402
    EXPRESSIONS,
    UNITS,
    CylinderGrid,
    Defects,
    DepthCamera,
    FaceKit,
    Scanner,
    apply,
    edge_use,
    face_normals,
    random_pose,
    rasterize,
    seen_by_any,
    vertex_normals,
    view_direction,
)

# Part of every cached scan's name: a change to any generator must change it.
GENERATOR_VERSION = "1"

NOSE_TIP, CHIN = 30, 8


def kind_rng(kind: str, seed: int, index: int) -> np.random.Generator:
    """The random numbers of scan `index` of `kind` in split `seed` (a kind's name, hashed,
    keeps kinds from sharing poses and scanners)."""
    return np.random.default_rng([zlib.crc32(kind.encode()), seed, index])


def actor_head(kit: FaceKit, seed: int, index: int, expression: str, rng, expressions=EXPRESSIONS):
    """Actor `index`'s head (cm) making `expression` at a random 50-100% of its weights, as
    synth.make_scan builds it: the identity depends on (seed, index) only."""
    coefficients = np.random.default_rng([seed, index]).normal(size=len(kit.identity))
    intensity = rng.uniform(0.5, 1.0)
    weights = {name: intensity * w for name, w in expressions[expression].items()}
    return kit.actor(coefficients, weights), weights


def cycled(index: int, expressions=EXPRESSIONS) -> str:
    return list(expressions)[index % len(expressions)]


def varied_defects(rng, scale: float = 1.0) -> Defects:
    """Raw-scan defects in random numbers around synth's (4 islands, 20 spikes, 2 holes, 1%
    duplicated triangles); `scale` shrinks them for scans that come cleaner."""
    return Defects(
        islands=int(rng.integers(1, 1 + round(6 * scale) + 1)),
        spikes=int(rng.integers(0, round(40 * scale) + 1)),
        holes=int(rng.integers(0, round(4 * scale) + 1)),
        duplicate_fraction=float(rng.uniform(0.0, 0.02 * scale)),
    )


def with_defects(positions, triangles, rays, truth, defects: Defects, rng):
    """synth's defects in synth's order: holes, spikes, islands, duplicated triangles."""
    border_zone = synth.near_border(triangles, len(positions), rings=3)
    positions, triangles = synth.punch_holes(positions, triangles, truth, defects, rng)
    positions = synth.add_spikes(positions, triangles, rays, truth, defects, rng)
    positions, triangles = synth.add_islands(positions, triangles, rays, border_zone, defects.islands, rng)
    return positions, synth.duplicate_triangles(triangles, defects.duplicate_fraction, rng)


def posed(kind: str, label: str, positions, triangles, truth, centroid, rng, details: dict) -> Scan:
    """The finished scan: everything (cm) through one random pose into a random unit."""
    unit = str(rng.choice(list(UNITS)))
    pose = random_pose(rng, UNITS[unit])
    return Scan(
        name=f"{kind}-{label}-{unit}",
        positions=apply(pose, positions).astype(np.float32),
        triangles=np.asarray(triangles).astype(np.int32),
        truth=apply(pose, truth),
        centroid=apply(pose, np.asarray(centroid, dtype=np.float64)[None])[0],
        mm_per_unit=10.0 / UNITS[unit],
        details={"kind": kind, "unit": unit, "pose": pose, "vertices": len(positions), **details},
    )


def scanner_details(scanner: Scanner, defects: Defects) -> dict:
    return {
        "spacing_mm": 10.0 * scanner.spacing,
        "noise_mm": 10.0 * scanner.noise,
        "pitch_degrees": scanner.pitch_degrees,
        "defects": {
            "islands": defects.islands,
            "spikes": defects.spikes,
            "holes": defects.holes,
            "duplicate_fraction": defects.duplicate_fraction,
        },
    }


def join(*meshes) -> tuple[np.ndarray, np.ndarray]:
    """One triangle list of several (positions, triangles) meshes: the union a range sampler
    takes the outermost surface of, so the parts need not be stitched."""
    positions, triangles, offset = [], [], 0
    for p, t in meshes:
        positions.append(p)
        triangles.append(t + offset)
        offset += len(p)
    return np.concatenate(positions), np.concatenate(triangles)


def crop(positions, triangles, rays, keep: np.ndarray):
    """The triangles whose corners are all kept, on their own vertices."""
    kept = triangles[keep[triangles].all(axis=1)]
    used, compact = np.unique(kept, return_inverse=True)
    return positions[used], compact.reshape(-1, 3), rays[used]


# ---------------------------------------------------------------------------------------------
# standard: synth's two-camera scan, its scanner varied


def standard(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """synth.make_scan of actor `index`, the expression cycling through EXPRESSIONS, by a
    two-camera scanner whose spacing (1.2 mm +-30%), noise (0.05-0.3 mm), pitch, side camera
    angle (20-45 degrees) and defect counts vary from scan to scan."""
    rng = kind_rng("standard", seed, index)
    expression = cycled(index)
    scanner = Scanner(
        spacing=0.12 * spacing_scale * rng.uniform(0.7, 1.3),
        noise=rng.uniform(0.005, 0.03),
        side_view_degrees=rng.uniform(20.0, 45.0),
        pitch_degrees=rng.uniform(-20.0, 5.0),
    )
    defects = varied_defects(rng)
    scan = synth.make_scan(kit, seed, index, expression, scanner, defects)
    scan.name = f"standard-{scan.name}"
    scan.details.update(kind="standard", vertices=len(scan.positions), **scanner_details(scanner, defects))
    return scan


# ---------------------------------------------------------------------------------------------
# Scanning all round: a grid that wraps, a dome over the top, shoulders under the ICT neck


def round_grid(positions, triangles, centre, bottom: float, spacing: float, face_radius: float, top_degrees: float):
    """Range samples all round a subject standing along the vertical through `centre`: rows are
    heights from `bottom` up to `centre` (horizontal rays from the axis), then elevations of a
    dome over the top (rays from `centre`, up to `top_degrees` above the horizontal); columns
    are angles round the axis, spaced to give `spacing` at `face_radius`, the last joining the
    first. Each sample is the outermost surface point on its ray."""
    width = int(np.ceil(2 * np.pi * face_radius / spacing))
    step = 2 * np.pi / width
    rel = positions - centre
    theta = np.arctan2(rel[:, 0], rel[:, 2])
    column = (theta + np.pi) / step
    rows = int(np.ceil((centre[1] - bottom) / spacing)) + 1
    bottom = centre[1] - (rows - 1) * spacing  # the last row is the dome's horizon
    flat = np.hypot(rel[:, 0], rel[:, 2])
    dome_radius = np.max(rel[:, 1])
    dome_step = spacing / dome_radius
    dome_rows = int(np.radians(top_degrees) / dome_step)
    elevation = np.arctan2(rel[:, 1], flat)
    wall = wrapped_raster(column, (positions[:, 1] - bottom) / spacing, flat, triangles, theta, width, rows)
    reach = np.linalg.norm(rel, axis=1)
    dome = wrapped_raster(column, elevation / dome_step - 1.0, reach, triangles, theta, width, dome_rows)
    tri, barycentric = (np.concatenate([a, b]) for a, b in zip(wall, dome))
    hit = tri >= 0
    points = np.einsum("nk,nkd->nd", barycentric, positions[triangles[np.maximum(tri, 0)]])
    normals = face_normals(positions, triangles)[np.maximum(tri, 0)]
    angle = np.tile(np.arange(width) * step - np.pi, rows + dome_rows)
    lift = np.concatenate([np.zeros(rows * width), np.repeat((np.arange(dome_rows) + 1) * dome_step, width)])
    rays = np.stack([np.sin(angle) * np.cos(lift), np.sin(lift), np.cos(angle) * np.cos(lift)], axis=1)
    return CylinderGrid(points, normals, hit, rays, width, wrap=True)


def wrapped_raster(column, row, depth, triangles, theta, width: int, height: int):
    """synth.rasterize on a grid whose columns wrap round: triangles across the seam (angles
    spanning more than half a turn) are drawn with their negative angles a turn on, and what
    falls beyond the last column is folded onto the first; the outermost surface wins.
    Returns, per cell (flattened), the triangle (-1 where none) and barycentric coordinates."""
    seam = np.ptp(theta[triangles], axis=1) > np.pi
    shifted = column + np.where(theta < 0, width, 0)
    pad = 2 + int(np.ceil(shifted[triangles[seam]].max(initial=width) - width))
    layers = []
    for uv_column, chosen in ((column, np.flatnonzero(~seam)), (shifted, np.flatnonzero(seam))):
        if len(chosen) == 0:
            continue
        subset = triangles[chosen]
        tri, barycentric = rasterize(np.stack([uv_column, row], axis=1), depth, subset, (height, width + pad))
        found = tri >= 0
        d = np.where(found, (barycentric * depth[subset[np.maximum(tri, 0)]]).sum(axis=1), -np.inf)
        ids = np.where(found, chosen[np.maximum(tri, 0)], -1)
        d, ids = d.reshape(height, -1), ids.reshape(height, -1)
        barycentric = barycentric.reshape(height, -1, 3)
        for turn in (slice(0, width), slice(width, width + pad)):
            fill = ((0, 0), (0, width - (turn.stop - turn.start)))
            layers.append(
                (
                    np.pad(d[:, turn], fill, constant_values=-np.inf),
                    np.pad(ids[:, turn], fill, constant_values=-1),
                    np.pad(barycentric[:, turn], (*fill, (0, 0))),
                )
            )
    best = np.stack([layer[0] for layer in layers]).argmax(axis=0)[None]
    ids = np.take_along_axis(np.stack([layer[1] for layer in layers]), best, axis=0)[0]
    barycentric = np.take_along_axis(np.stack([layer[2] for layer in layers]), best[..., None], axis=0)[0]
    return ids.ravel(), barycentric.reshape(-1, 3)


def neck_loop(positions, triangles) -> np.ndarray:
    """The vertices of the ICT head's neck cut, in order round the loop: the boundary loop
    through the mesh's lowest boundary vertex."""
    edges, uses = edge_use(triangles)
    border = edges[uses == 1]
    neighbours: dict[int, list[int]] = {}
    for a, b in border.tolist():
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    start = min(neighbours, key=lambda v: positions[v, 1])
    loop, previous = [start], None
    while True:
        following = next(v for v in neighbours[loop[-1]] if v != previous)
        if following == start:
            return np.array(loop)
        previous = loop[-1]
        loop.append(following)


def outward(positions, triangles, centre) -> np.ndarray:
    """The triangles wound so that their normals point away from the vertical through
    `centre`, judged by the mesh as a whole."""
    middle = positions[triangles].mean(axis=1) - centre
    middle[:, 1] = 0.0
    if np.einsum("nd,nd->", face_normals(positions, triangles), middle) < 0:
        return triangles[:, ::-1]
    return triangles


def band(rings: np.ndarray) -> np.ndarray:
    """Triangles joining consecutive closed rings of a (R, N, 3) vertex array, ring by ring."""
    count, n = rings.shape[:2]
    a = (np.arange(count - 1)[:, None] * n + np.arange(n)[None]).ravel()
    b = a - a % n + (a + 1) % n
    return np.concatenate([np.stack([a, b, b + n], axis=1), np.stack([a, b + n, a + n], axis=1)])


def skirt(positions, loop, length: float, step: float = 0.5):
    """The neck cut continued straight down by `length` (cm): a band that carries the ICT neck
    into whatever body is put under it, so that no ray passes between the two."""
    drop = np.arange(1, int(np.ceil(length / step)) + 1) * step
    rings = positions[loop][None] - drop[:, None, None] * synth.UP
    rings = np.concatenate([positions[loop][None], rings])
    return rings.reshape(-1, 3), band(rings)


def smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3 - 2 * t)


def shoulders(loop_points: np.ndarray, length: float, rng, columns: int = 256, row_step: float = 0.4):
    """A smooth procedural torso under the ICT neck: shoulders 38-46 cm wide and the upper
    chest down to `length` cm under the shoulder line, as a superellipse cross-section round
    the neck's vertical whose half-width and front and back depths each grow from a thin core
    (hidden inside the neck) to their full size with a smoothstep. The width grows from the
    neck down to the shoulder line, at about the height of the cut's front (the sternal
    notch); the front from a little above the notch, the back from above the cut's back, so the
    neck (and its skirt) enters the torso with a crease where the two surfaces cross, as a
    trapezius does. Returns positions, triangles and the torso's lowest height."""
    x, y, z = loop_points.T
    centre_z = (z.max() + z.min()) / 2
    notch, back_cut = y[z.argmax()], y[z.argmin()]
    shoulder_line = notch + rng.uniform(-1.0, 2.0)
    core = 3.5
    half_width = rng.uniform(19.0, 23.0)
    front = z.max() - centre_z + rng.uniform(1.5, 3.0)
    back = centre_z - z.min() + rng.uniform(1.5, 3.0)
    top, bottom = shoulder_line + rng.uniform(8.0, 10.0), shoulder_line - length
    heights = np.arange(top, bottom - row_step / 2, -row_step)[:, None]

    def grow(full, start, end):
        return core + (full - core) * smoothstep((start - heights) / (start - end))

    a = grow(half_width, top, shoulder_line)
    b_front = grow(front, notch + 4.0, notch - rng.uniform(6.0, 9.0))
    b_back = grow(back, back_cut + 3.0, back_cut - rng.uniform(3.0, 6.0))
    theta = np.arange(columns) * 2 * np.pi / columns - np.pi
    b = np.where(np.cos(theta) > 0, b_front, b_back)
    power = rng.uniform(2.3, 3.0)
    radius = (np.abs(np.sin(theta) / a) ** power + np.abs(np.cos(theta) / b) ** power) ** (-1 / power)
    rings = np.stack(
        [x.mean() + radius * np.sin(theta), np.broadcast_to(heights, radius.shape), centre_z + radius * np.cos(theta)],
        axis=2,
    )
    return rings.reshape(-1, 3), band(rings), float(bottom)


def head_on_shoulders(kit: FaceKit, head: np.ndarray, chest: float, rng):
    """The actor's head with a procedural torso (`shoulders`) under it, the neck cut carried
    down into it by a skirt: one triangle list for the range sampler, its lowest height and
    the middle of the neck cut (the neck's vertical stays inside the body all the way up,
    where the vertical through the head's middle passes in front of the neck)."""
    loop = neck_loop(head, kit.triangles)
    torso, torso_triangles, bottom = shoulders(head[loop], chest, rng)
    hem, hem_triangles = skirt(head, loop, length=head[loop, 1].min() - bottom - 0.5)
    centre = head[loop].mean(axis=0)
    positions, triangles = join(
        (head, kit.triangles),
        (hem, outward(hem, hem_triangles, centre)),
        (torso, outward(torso, torso_triangles, centre)),
    )
    middle = (head[loop].min(axis=0) + head[loop].max(axis=0)) / 2
    return positions, triangles, bottom, middle


def ring_of_views(rng, low: int = 4, high: int = 8, top_chance: float = 0.5):
    """Camera directions all round: `low` to `high` cameras evenly round the vertical (random
    phase, +-10 degrees of jitter, each pitched -20..40 degrees), and with `top_chance` one
    more looking down from 55-75 degrees. Returns the unit vectors and their (yaw, pitch)."""
    count = int(rng.integers(low, high + 1))
    yaws = rng.uniform(0, 360) + 360.0 * np.arange(count) / count + rng.uniform(-10, 10, size=count)
    pitches = rng.uniform(-20.0, 40.0, size=count)
    angles = list(zip(yaws.tolist(), pitches.tolist()))
    if rng.uniform() < top_chance:
        angles.append((float(rng.uniform(0, 360)), float(rng.uniform(55.0, 75.0))))
    return [view_direction(yaw, pitch) for yaw, pitch in angles], [(yaw % 360, pitch) for yaw, pitch in angles]


def scan_all_round(positions, triangles, truth, views, scanner: Scanner, axis, bottom: float, top_degrees: float, rng):
    """The raw scan of a subject (cm, Y up, face toward +Z) on a `round_grid` about the
    vertical through `axis`, its dome centred there at eye level, kept where a camera along
    one of `views` sees it, meshed, with noise along each ray: positions, triangles, rays and
    the cameras."""
    cameras = [DepthCamera(view, positions, triangles, scanner.camera_pixel) for view in views]
    centre = np.array([axis[0], truth[36:48, 1].mean(), axis[2]])
    face_radius = float(np.median(np.hypot(*(truth - centre)[:, [0, 2]].T)))
    grid = round_grid(positions, triangles, centre, bottom, scanner.spacing, face_radius, top_degrees)
    seen = seen_by_any(cameras, grid.points, grid.normals, scanner)
    positions, triangles, rays = grid.mesh(grid.hit & seen, scanner.max_edge_steps * scanner.spacing)
    positions = positions + rng.normal(scale=scanner.noise, size=(len(positions), 1)) * rays
    return positions, triangles, rays, cameras


def truth_seen(cameras, kit: FaceKit, head: np.ndarray, scanner: Scanner) -> np.ndarray:
    normals = vertex_normals(head, kit.triangles)[kit.landmarks]
    return seen_by_any(cameras, head[kit.landmarks], normals, scanner)


def whole_head(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """The head all round, the whole neck and the top of the shoulders and chest, seen by 4-8
    cameras spread round it (plus, half the time, one from above), at 1 mm +-30% at the
    face. The ICT head has no body, so `head_on_shoulders` puts a procedural torso under it.
    What no camera sees (under the chin, inside the ears, often the crown) becomes holes."""
    rng = kind_rng("whole_head", seed, index)
    expression = cycled(index)
    head, weights = actor_head(kit, seed, index, expression, rng)
    truth = head[kit.landmarks]
    scanner = Scanner(
        spacing=0.1 * spacing_scale * rng.uniform(0.7, 1.3),
        noise=rng.uniform(0.005, 0.03),
        camera_pixel=0.1,
        max_view_angle_degrees=rng.uniform(70.0, 80.0),
        pitch_degrees=float("nan"),
    )
    chest = rng.uniform(8.0, 14.0)
    body, body_triangles, bottom, axis = head_on_shoulders(kit, head, chest, rng)
    views, angles = ring_of_views(rng)
    positions, triangles, rays, cameras = scan_all_round(
        body, body_triangles, truth, views, scanner, axis, bottom, 85.0, rng
    )
    centroid = positions.mean(axis=0)
    seen = truth_seen(cameras, kit, head, scanner)
    defects = varied_defects(rng)
    positions, triangles = with_defects(positions, triangles, rays, truth, defects, rng)
    details = {
        "actor": index,
        "expression": expression,
        "weights": weights,
        "cameras": angles,
        "chest_cm": chest,
        "truth_seen": seen,
        **scanner_details(scanner, defects),
    }
    return posed("whole_head", f"actor{index:02d}-{expression}", positions, triangles, truth, centroid, rng, details)


# ---------------------------------------------------------------------------------------------
# face_crop: the face as research datasets store it


def face_crop(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """A frontal(ish) scan (one to three cameras: a frontal one turned up to 15 degrees, and
    zero to two side ones at 20-40 degrees) cut the way face datasets store faces: a ball of
    radius 8-10 cm round the nose tip (tight: brows to chin; generous: forehead and ears),
    always large enough to keep the chin, and cut 1-3 cm under the chin. Spacing 1 mm +-30%,
    and fewer defects than a raw scan (datasets are cleaned, not perfectly)."""
    rng = kind_rng("face_crop", seed, index)
    expression = cycled(index)
    head, weights = actor_head(kit, seed, index, expression, rng)
    truth = head[kit.landmarks]
    scanner = Scanner(
        spacing=0.1 * spacing_scale * rng.uniform(0.7, 1.3),
        noise=rng.uniform(0.005, 0.03),
        pitch_degrees=rng.uniform(-15.0, 10.0),
    )
    yaws = [rng.uniform(-15.0, 15.0)]
    for _ in range(int(rng.integers(0, 3))):
        yaws.append(float(rng.choice([-1.0, 1.0]) * rng.uniform(20.0, 40.0)))
    views = [view_direction(yaw, scanner.pitch_degrees) for yaw in yaws]
    positions, triangles, rays, cameras = synth.resample_views(head, kit.triangles, truth, views, scanner, rng)
    nose, chin = truth[NOSE_TIP], truth[CHIN]
    radius = max(rng.uniform(8.0, 10.0), np.linalg.norm(chin - nose) + 0.5)
    below_chin = rng.uniform(1.0, 3.0)
    keep = (np.linalg.norm(positions - nose, axis=1) <= radius) & (positions[:, 1] >= chin[1] - below_chin)
    positions, triangles, rays = crop(positions, triangles, rays, keep)
    centroid = positions.mean(axis=0)
    seen = truth_seen(cameras, kit, head, scanner) & (np.linalg.norm(truth - nose, axis=1) <= radius)
    seen &= truth[:, 1] >= chin[1] - below_chin
    defects = varied_defects(rng, scale=0.5)
    positions, triangles = with_defects(positions, triangles, rays, truth, defects, rng)
    details = {
        "actor": index,
        "expression": expression,
        "weights": weights,
        "camera_yaws": yaws,
        "crop_radius_mm": 10.0 * radius,
        "cut_below_chin_mm": 10.0 * below_chin,
        "truth_seen": seen,
        **scanner_details(scanner, defects),
    }
    return posed("face_crop", f"actor{index:02d}-{expression}", positions, triangles, truth, centroid, rng, details)


KINDS = {
    "standard": standard,
    "whole_head": whole_head,
    "face_crop": face_crop,
}


def self_check(names: list[str]) -> None:
    """One scan of each kind: its size, the time it took, and how far the true points a camera
    saw lie from its surface (they are the actor's own vertices, so within the noise and the
    grid's cut across creases)."""
    kit = FaceKit.load()
    for name in names:
        start = time.perf_counter()
        scan = KINDS[name](kit, 0, 0)
        seconds = time.perf_counter() - start
        info = fidmark.Mesh(scan.positions, scan.triangles).info()
        seen = np.asarray(scan.details.get("truth_seen", np.ones(len(scan.truth), dtype=bool)))
        gaps = nearest_vertex_mm(scan, seen)
        print(
            f"{scan.name}: {info['vertices']} vertices, {info['components']} components, "
            f"{info['boundary_loops']} boundary loops, {seconds:.1f} s; {seen.sum()}/68 true points seen, "
            f"nearest vertex median {np.median(gaps):.2f} mm, max {gaps.max():.2f} mm"
        )


def nearest_vertex_mm(scan: Scan, points: np.ndarray) -> np.ndarray:
    """Distance (mm) from each selected true point to the scan's nearest vertex."""
    positions = scan.positions.astype(np.float64)
    return np.array([np.linalg.norm(positions - p, axis=1).min() for p in scan.truth[points]]) * scan.mm_per_unit


if __name__ == "__main__":
    self_check(sys.argv[1:] or list(KINDS))
