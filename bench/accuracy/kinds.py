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

import functools
import sys
import time
import zlib
from pathlib import Path

import numpy as np

import fidmark

sys.path.insert(0, str(Path(__file__).resolve().parent))
import james  # noqa: E402
import synth  # noqa: E402
from scan import Scan  # noqa: E402
from synth import (  # noqa: E402
    EXPRESSIONS,
    UNITS,
    CylinderGrid,
    Defects,
    DepthCamera,
    REPO,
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
GENERATOR_VERSION = "2"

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
        islands=int(rng.integers(1, round(6 * scale) + 1)),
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


def submesh(positions, triangles, chosen: np.ndarray, *attributes):
    """The triangles with all corners chosen, on their own vertices (and those vertices'
    values of each per-vertex array in `attributes`)."""
    kept = triangles[chosen[triangles].all(axis=1)]
    used, compact = np.unique(kept, return_inverse=True)
    return positions[used], compact.reshape(-1, 3), *(a[used] for a in attributes)


# ---------------------------------------------------------------------------------------------
# standard: synth's two-camera scan, its scanner varied


def standard(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """synth.make_scan of actor `index`, the expression cycling through EXPRESSIONS, by a
    two-camera scanner whose spacing (1.2 mm +-30%), noise (0.05-0.3 mm), pitch, side camera
    angle (20-45 degrees) and defect counts vary from scan to scan (`standard_like`)."""
    return standard_like("standard", kit, seed, index, spacing=0.12 * spacing_scale)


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
    middle = (head[loop].min(axis=0) + head[loop].max(axis=0)) / 2
    positions, triangles = join(
        (head, kit.triangles),
        (hem, outward(hem, hem_triangles, middle)),
        (torso, outward(torso, torso_triangles, middle)),
    )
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


def scanned_all_round(kit: FaceKit, head, truth, body, body_triangles, views, scanner: Scanner, axis, bottom, rng):
    """A head on a body scanned all round by `views` (up to 85 degrees over the crown), with the
    usual defects: positions, triangles, the centroid before the defects, which true points a
    camera saw, and the defects drawn."""
    positions, triangles, rays, cameras = scan_all_round(
        body, body_triangles, truth, views, scanner, axis, bottom, 85.0, rng
    )
    centroid = positions.mean(axis=0)
    seen = truth_seen(cameras, kit, head, scanner)
    defects = varied_defects(rng)
    positions, triangles = with_defects(positions, triangles, rays, truth, defects, rng)
    return positions, triangles, centroid, seen, defects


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
    cameras spread round it (plus, half the time, one from above), at 1.1 mm +-30% at the
    face. The ICT head has no body, so `head_on_shoulders` puts a procedural torso under it.
    What no camera sees (under the chin, inside the ears, often the crown) becomes holes."""
    rng = kind_rng("whole_head", seed, index)
    expression = cycled(index)
    head, weights = actor_head(kit, seed, index, expression, rng)
    truth = head[kit.landmarks]
    scanner = Scanner(
        spacing=0.11 * spacing_scale * rng.uniform(0.7, 1.3),
        noise=rng.uniform(0.005, 0.03),
        camera_pixel=0.1,
        max_view_angle_degrees=rng.uniform(70.0, 80.0),
        pitch_degrees=float("nan"),
    )
    chest = rng.uniform(8.0, 14.0)
    body, body_triangles, bottom, axis = head_on_shoulders(kit, head, chest, rng)
    views, angles = ring_of_views(rng)
    positions, triangles, centroid, seen, defects = scanned_all_round(
        kit, head, truth, body, body_triangles, views, scanner, axis, bottom, rng
    )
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
    positions, triangles, rays = submesh(positions, triangles, keep, rays)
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



# ---------------------------------------------------------------------------------------------
# frontal: one range camera


def frontal(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """One depth camera in front (a Kinect- or phone-like range image), turned up to 25 degrees
    in yaw and pitch: its depth image of the head on the procedural shoulders (1-2 mm pixels,
    orthographic) is meshed as it is, two triangles per pixel cell, leaving out triangles
    across a depth jump (an edge over 3-5 pixels) and what is not in view. The depth noise is
    0.05-0.5 mm, and the few defects of a depth map: spikes at the silhouette, some holes."""
    rng = kind_rng("frontal", seed, index)
    expression = cycled(index)
    head, weights = actor_head(kit, seed, index, expression, rng)
    truth = head[kit.landmarks]
    pixel = rng.uniform(0.1, 0.2) * spacing_scale
    yaw, pitch = rng.uniform(-25.0, 25.0, size=2)
    scanner = Scanner(spacing=pixel, noise=rng.uniform(0.005, 0.05), pitch_degrees=pitch)
    body, body_triangles, _, _ = head_on_shoulders(kit, head, rng.uniform(5.0, 15.0), rng)
    camera = DepthCamera(view_direction(yaw, pitch), body, body_triangles, pixel)
    positions, triangles, rays = mesh_depth_image(camera, rng.uniform(3.0, 5.0) * pixel)
    positions = positions + rng.normal(scale=scanner.noise, size=(len(positions), 1)) * rays
    centroid = positions.mean(axis=0)
    seen = truth_seen([DepthCamera(camera.direction, body, body_triangles, 0.05)], kit, head, scanner)
    defects = varied_defects(rng, scale=0.5)
    positions, triangles = with_defects(positions, triangles, rays, truth, defects, rng)
    details = {
        "actor": index,
        "expression": expression,
        "weights": weights,
        "camera_yaw_degrees": yaw,
        "truth_seen": seen,
        **scanner_details(scanner, defects),
    }
    return posed("frontal", f"actor{index:02d}-{expression}", positions, triangles, truth, centroid, rng, details)


def mesh_depth_image(camera: DepthCamera, max_edge: float):
    """A depth camera's image as a mesh: each pixel with a depth becomes the surface point at
    its centre, and the pixel grid is triangulated as synth's range grid is (shorter diagonal,
    no edge over `max_edge`). Returns positions, triangles and each vertex's ray (toward the
    camera)."""
    height, width = camera.shape
    row, column = np.divmod(np.arange(height * width), width)
    image = camera.origin + np.stack([column, row], axis=1) * camera.pixel
    depth = np.where(np.isfinite(camera.depth), camera.depth, 0.0)
    points = image[:, :1] * camera.right + image[:, 1:] * camera.up + depth[:, None] * camera.direction
    rays = np.broadcast_to(camera.direction, points.shape)
    grid = CylinderGrid(points, np.zeros_like(points), np.isfinite(camera.depth), rays, width)
    return grid.mesh(grid.hit, max_edge)


# ---------------------------------------------------------------------------------------------
# low_res, high_res, expressions: the standard scanner at other densities, other faces


def low_res(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """A coarse two-camera scan: about 10k vertices, 2-2.6 mm between samples at the face, the
    grid 75-95 degrees either side of the face and 2-5 cm under the chin."""
    return standard_like(
        "low_res", kit, seed, index, spacing=0.2 * spacing_scale, spread=(1.0, 1.3),
        sweep_degrees=(75.0, 95.0), neck_below_chin=(2.0, 5.0),
    )


def high_res(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """A dense two-camera scan: about a million vertices, 0.275 mm (0.25-0.3 mm) between samples
    at the face. ICT FaceKit's own facets are a few millimetres, so the extra samples add no
    shape: this kind tests the estimate's speed and robustness on a large mesh."""
    return standard_like("high_res", kit, seed, index, spacing=0.0275 * spacing_scale, spread=(0.9, 1.1))


# ARKit weights of the expressions kind, at full intensity (a scan uses 50-100% of them).
WIDE_EXPRESSIONS = {
    "strong_smile": {"mouthSmile_L": 1.0, "mouthSmile_R": 1.0, "cheekSquint_L": 0.5, "cheekSquint_R": 0.5},
    "jaw_open_wide": {"jawOpen": 0.6},
    "pucker": {"mouthPucker": 0.9},
    "funnel": {"mouthFunnel": 0.8, "jawOpen": 0.15},
    "mouth_left": {"mouthLeft": 0.8},
    "mouth_right": {"mouthRight": 0.8},
    "blink": {"eyeBlink_L": 1.0, "eyeBlink_R": 1.0},
    "brow_down": {"browDown_L": 0.9, "browDown_R": 0.9},
    "cheek_puff": {"cheekPuff_L": 1.0, "cheekPuff_R": 1.0},
    "frown": {"mouthFrown_L": 0.8, "mouthFrown_R": 0.8, "browDown_L": 0.4, "browDown_R": 0.4},
    "open_smile": {"mouthSmile_L": 0.8, "mouthSmile_R": 0.8, "jawOpen": 0.3},
    "sneer": {"noseSneer_L": 0.8, "noseSneer_R": 0.8, "mouthUpperUp_L": 0.5, "mouthUpperUp_R": 0.5},
    "surprise": {
        "browInnerUp_L": 1.0, "browInnerUp_R": 1.0, "browOuterUp_L": 1.0, "browOuterUp_R": 1.0,
        "eyeWide_L": 0.8, "eyeWide_R": 0.8, "jawOpen": 0.4,
    },
    "lips_rolled": {"mouthRollLower": 0.8, "mouthRollUpper": 0.8, "mouthPress_L": 0.6, "mouthPress_R": 0.6},
}


def expressions(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """The standard scan of faces further from the template's neutral: the expression cycles
    through WIDE_EXPRESSIONS (strong and open smiles, jaw wide open, pucker, funnel, mouth to
    either side, blink, brows down, cheeks puffed, frown, sneer, surprise, lips rolled in)."""
    return standard_like("expressions", kit, seed, index, spacing=0.12 * spacing_scale, expressions=WIDE_EXPRESSIONS)


def standard_like(
    kind: str, kit: FaceKit, seed: int, index: int, spacing: float, spread=(0.7, 1.3),
    sweep_degrees=(110.0, 110.0), neck_below_chin=(6.0, 6.0), expressions=EXPRESSIONS,
) -> Scan:
    """synth.make_scan of actor `index` (the expression cycling through `expressions`) by a
    two-camera scanner drawn for `kind`: spacing `spacing` cm times a factor in `spread`,
    noise 0.05-0.3 mm, pitch -20..5 degrees, the side camera 20-45 degrees to either side,
    the grid's sweep and depth under the chin in the given ranges, random defect counts; all
    drawn from the kind's own random numbers, so kinds do not share poses."""
    rng = kind_rng(kind, seed, index)
    expression = cycled(index, expressions)
    scanner = Scanner(
        spacing=spacing * rng.uniform(*spread),
        noise=rng.uniform(0.005, 0.03),
        side_view_degrees=rng.uniform(20.0, 45.0),
        pitch_degrees=rng.uniform(-20.0, 5.0),
        sweep_degrees=rng.uniform(*sweep_degrees),
        neck_below_chin=rng.uniform(*neck_below_chin),
    )
    defects = varied_defects(rng)
    scan = synth.make_scan(kit, seed, index, expression, scanner, defects, expressions, rng)
    scan.name = f"{kind}-{scan.name}"
    scan.details.update(
        kind=kind, vertices=len(scan.positions), sweep_degrees=scanner.sweep_degrees,
        neck_below_chin_mm=10.0 * scanner.neck_below_chin, **scanner_details(scanner, defects),
    )
    return scan



# ---------------------------------------------------------------------------------------------
# hair: the bald ICT actors given hair as a scanner records it


def hair(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """The actor with hair (`hair_shell`: a rough shell 1-4 cm thick over the scalp, the back
    of the head and the top of the forehead, ragged at its edge, with gaps), scanned half the
    time by the standard two cameras and half the time all round as `whole_head` is."""
    rng = kind_rng("hair", seed, index)
    expression = cycled(index)
    head, weights = actor_head(kit, seed, index, expression, rng)
    truth = head[kit.landmarks]
    shell, shell_triangles, style = hair_shell(kit, head, truth, rng)
    defects = varied_defects(rng)
    if rng.uniform() < 0.5:
        scanner = Scanner(
            spacing=0.12 * spacing_scale * rng.uniform(0.7, 1.3),
            noise=rng.uniform(0.005, 0.03),
            side_view_degrees=float(rng.choice([-1.0, 1.0]) * rng.uniform(20.0, 45.0)),
            pitch_degrees=rng.uniform(-20.0, 5.0),
        )
        views = [view_direction(yaw, scanner.pitch_degrees) for yaw in (0.0, scanner.side_view_degrees)]
        subject, subject_triangles = join((head, kit.triangles), (shell, shell_triangles))
        positions, triangles, rays, cameras = synth.resample_views(
            subject, subject_triangles, truth, views, scanner, rng
        )
        scanned = {"scanner": "two cameras", "side_view_degrees": scanner.side_view_degrees}
    else:
        scanner = Scanner(
            spacing=0.1 * spacing_scale * rng.uniform(0.7, 1.3),
            noise=rng.uniform(0.005, 0.03),
            camera_pixel=0.1,
            pitch_degrees=float("nan"),
        )
        body, body_triangles, bottom, axis = head_on_shoulders(kit, head, rng.uniform(8.0, 14.0), rng)
        subject, subject_triangles = join((body, body_triangles), (shell, shell_triangles))
        views, angles = ring_of_views(rng)
        positions, triangles, rays, cameras = scan_all_round(
            subject, subject_triangles, truth, views, scanner, axis, bottom, 85.0, rng
        )
        scanned = {"scanner": "all round", "cameras": angles}
    centroid = positions.mean(axis=0)
    seen = truth_seen(cameras, kit, head, scanner)
    positions, triangles = with_defects(positions, triangles, rays, truth, defects, rng)
    details = {
        "actor": index,
        "expression": expression,
        "weights": weights,
        "hair": style,
        "truth_seen": seen,
        **scanned,
        **scanner_details(scanner, defects),
    }
    return posed("hair", f"actor{index:02d}-{expression}", positions, triangles, truth, centroid, rng, details)


def hair_shell(kit: FaceKit, head: np.ndarray, truth: np.ndarray, rng):
    """Hair as a scanner records it: the scalp (the head's outward-facing skin above a
    hairline) subdivided to a few millimetres and pushed out along its normals by a thickness
    of 1-4 cm, thicker on top, plus blobs (some negative: gaps where the scalp shows), plus
    roughness: 1-4 mm drawn at the head mesh's vertices (tufts about a centimetre across) and
    0.2-0.8 mm at every vertex. The hairline runs 1.5-4 cm above the brows in front down to
    the nape (-1..3 cm from the chin's height) behind, wavering by up to a centimetre; the
    thickness rises over its first 0.5-2 cm, and the shell ends where it is thinner than
    1.5 mm, which leaves the edge ragged. Returns the shell's positions, triangles and what
    was drawn."""
    centre = np.array([truth[:, 0].mean(), truth[36:48, 1].mean(), (head[:, 2].min() + head[:, 2].max()) / 2])
    front = truth[17:27, 1].max() + rng.uniform(1.5, 4.0)
    nape = truth[CHIN, 1] + rng.uniform(-1.0, 3.0)
    waves = np.arange(2, 9)
    amplitude = rng.uniform(0.0, 1.0) * rng.uniform(0.3, 1.0, size=len(waves)) / waves
    phase = rng.uniform(0, 2 * np.pi, size=len(waves))

    def hairline(points):
        theta = np.arctan2(points[:, 0] - centre[0], points[:, 2] - centre[2])
        wavering = (amplitude * np.sin(np.outer(theta, waves) + phase)).sum(axis=1)
        return front + (nape - front) * (1 - np.cos(theta)) / 2 + wavering

    normals = vertex_normals(head, kit.triangles)
    away = head - centre
    facing_out = np.einsum("nd,nd->n", normals, away) > 0.3 * np.linalg.norm(away, axis=1)
    ramp = rng.uniform(0.5, 2.0)
    scalp = facing_out & (head[:, 1] > hairline(head) - 1.0)
    roughness = rng.uniform(0.1, 0.4), rng.uniform(0.02, 0.08)
    tufts = rng.normal(scale=roughness[0], size=len(head))
    positions, triangles, normals, tufts = subdivide(*subdivide(*submesh(head, kit.triangles, scalp, normals, tufts)))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    top = np.clip((positions[:, 1] - centre[1]) / (head[:, 1].max() - centre[1]), 0.0, 1.0)
    full = rng.uniform(1.0, 4.0)
    thickness = full * smoothstep((positions[:, 1] - hairline(positions)) / ramp) * (0.6 + 0.4 * top)
    blobs = int(rng.integers(15, 41))
    for middle in positions[rng.choice(len(positions), size=blobs)]:
        spread = rng.uniform(1.0, 3.0)
        bump = np.exp(-0.5 * (np.linalg.norm(positions - middle, axis=1) / spread) ** 2)
        thickness += full * rng.uniform(-0.8, 0.6) * bump * (thickness > 0)
    thickness += (tufts + rng.normal(scale=roughness[1], size=len(thickness))) * (thickness > 0)
    grown = thickness > 0.15
    shell = positions + thickness[:, None] * normals
    kept = triangles[grown[triangles].all(axis=1)]
    used, compact = np.unique(kept, return_inverse=True)
    style = {
        "thickness_cm": full,
        "hairline_above_brows_cm": front - truth[17:27, 1].max(),
        "nape_above_chin_cm": nape - truth[CHIN, 1],
        "ramp_cm": ramp,
        "blobs": blobs,
        "roughness_mm": [10.0 * r for r in roughness],
    }
    return shell[used], compact.reshape(-1, 3), style


def subdivide(positions, triangles, *attributes):
    """One midpoint subdivision: each triangle into four, each per-vertex array in
    `attributes` averaged at the midpoints like the positions."""
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    ab, bc, ca = len(positions) + inverse.reshape(3, -1)
    a, b, c = triangles.T
    split = np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    midpoints = [np.concatenate([values, values[unique].mean(axis=1)]) for values in (positions, *attributes)]
    return midpoints[0], split, *midpoints[1:]



# ---------------------------------------------------------------------------------------------
# james: the real scan, posed, in other units, and cropped as datasets crop


def james_kind(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """menpo3d's james (james.py) in a random pose and unit: even indices whole, odd ones cut
    to a face-only ball of radius 7-10 cm round its nose tip (the true points outside the
    ball stay in the truth). `kit` and `spacing_scale` are unused: the scan is what it is."""
    rng = kind_rng("james", seed, index)
    scan = james_scan()
    positions = scan.positions.astype(np.float64) / 10.0  # mm -> cm, the unit `posed` expects
    truth = scan.truth / 10.0
    triangles, seen, details = scan.triangles, np.ones(len(truth), dtype=bool), {}
    label = "whole"
    if index % 2:
        radius = rng.uniform(7.0, 10.0)
        keep = np.linalg.norm(positions - truth[NOSE_TIP], axis=1) <= radius
        positions, triangles = submesh(positions, triangles, keep)
        seen = np.linalg.norm(truth - truth[NOSE_TIP], axis=1) <= radius
        details["crop_radius_mm"] = 10.0 * radius
        label = f"ball{10.0 * radius:.0f}mm"
    details["truth_seen"] = seen
    return posed("james", f"{index:02d}-{label}", positions, triangles, truth, positions.mean(axis=0), rng, details)


@functools.lru_cache(maxsize=1)
def james_scan() -> Scan:
    return james.load_scan()


# ---------------------------------------------------------------------------------------------
# upper_body, full_body: the ICT head on the MakeHuman body


def upper_body(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """Head, neck, shoulders, chest and arms down to the elbows (about 55 cm tall) on the
    MakeHuman body (`head_on_body`), scanned all round by 6-10 cameras at 1.5 mm +-30%."""
    return body_scan("upper_body", kit, seed, index, spacing=0.15 * spacing_scale, cameras=(6, 10), to_elbows=True)


def full_body(kit: FaceKit, seed: int, index: int, spacing_scale: float = 1.0) -> Scan:
    """The whole standing body (1.6-1.9 m) on the MakeHuman body (`head_on_body`), as a
    photogrammetry rig all round records it: 8-16 cameras, 2-3 mm between samples at the face."""
    return body_scan("full_body", kit, seed, index, spacing=0.25 * spacing_scale, cameras=(8, 16), to_elbows=False)


def body_scan(kind: str, kit: FaceKit, seed: int, index: int, spacing: float, cameras, to_elbows: bool) -> Scan:
    """The actor's head on the MakeHuman body scanned all round (`scan_all_round`) by a ring
    of `cameras` (low, high) cameras, at `spacing` cm +-20% at the face."""
    rng = kind_rng(kind, seed, index)
    expression = cycled(index)
    head, weights = actor_head(kit, seed, index, expression, rng)
    truth = head[kit.landmarks]
    scanner = Scanner(
        spacing=spacing * rng.uniform(0.8, 1.2),
        noise=rng.uniform(0.005, 0.03),
        camera_pixel=0.1 if to_elbows else 0.2,
        pitch_degrees=float("nan"),
    )
    body, body_triangles, bottom, axis, placement = head_on_body(kit, head, rng, to_elbows)
    views, angles = ring_of_views(rng, *cameras)
    positions, triangles, centroid, seen, defects = scanned_all_round(
        kit, head, truth, body, body_triangles, views, scanner, axis, bottom, rng
    )
    details = {
        "actor": index,
        "expression": expression,
        "weights": weights,
        "cameras": angles,
        "body": placement,
        "height_cm": float(np.ptp(positions[:, 1])),
        "truth_seen": seen,
        **scanner_details(scanner, defects),
    }
    return posed(kind, f"actor{index:02d}-{expression}", positions, triangles, truth, centroid, rng, details)


def head_on_body(kit: FaceKit, head: np.ndarray, rng, to_elbows: bool):
    """The actor's head on the MakeHuman base mesh's body, its own head cut off at mid neck
    (MAKEHUMAN_NECK_CUT). The body is scaled by 0.96-1.08 (a neck about 10 cm wide, inside
    the ICT necks, and a body 1.65-1.85 m tall with the ICT head), centred under the neck
    cut, and lowered so that its neck joint (the base of the neck) is 0-2 cm under the back
    of the cut; the ICT neck is carried down into it by a skirt, as in `head_on_shoulders`.
    With `to_elbows`, the body ends at the elbows. Returns one triangle list, its lowest
    height, the middle of the neck cut and how the body was placed."""
    body, body_triangles = makehuman_body()
    loop = neck_loop(head, kit.triangles)
    middle = (head[loop].min(axis=0) + head[loop].max(axis=0)) / 2
    neck_middle = body[body[:, 1] > MAKEHUMAN_NECK_CUT - 0.1, 2].mean()
    scale = rng.uniform(9.6, 10.8)
    drop = rng.uniform(0.0, 2.0)
    placed = scale * body + [
        middle[0],
        head[loop, 1].max() - drop - scale * MAKEHUMAN_NECK_JOINT[1],
        middle[2] - scale * neck_middle,
    ]
    if to_elbows:
        elbow = placed[:, 1].min() + scale * (MAKEHUMAN_ELBOW[1] - body[:, 1].min())
        placed, body_triangles = submesh(placed, body_triangles, placed[:, 1] >= elbow)
    hem, hem_triangles = skirt(head, loop, length=np.ptp(head[loop, 1]) + 8.0)
    positions, triangles = join(
        (head, kit.triangles),
        (hem, outward(hem, hem_triangles, middle)),
        (placed, outward(placed, body_triangles, middle)),
    )
    placement = {"scale_to_cm": float(scale), "neck_joint_below_cut_cm": float(drop)}
    return positions, triangles, float(placed[:, 1].min()), middle, placement


MAKEHUMAN = REPO / ".cache" / "anny" / "anny" / "data" / "mpfb2" / "3dobjs" / "base.obj"
# In the base mesh's decimetres (Y up, facing +Z): its neck joint (the base of the neck), its
# left elbow joint (each the mean of its joint cube's vertices) and the height its head is cut at.
MAKEHUMAN_NECK_JOINT = np.array([0.0, 5.89, 0.068])
MAKEHUMAN_ELBOW = np.array([3.129, 3.493, 0.132])
MAKEHUMAN_NECK_CUT = 6.05


@functools.lru_cache(maxsize=1)
def makehuman_body() -> tuple[np.ndarray, np.ndarray]:
    """The MakeHuman base mesh's skin (CC0; decimetres, Y up, facing +Z) without its head:
    the quads of the OBJ's `body` group below MAKEHUMAN_NECK_CUT, split into triangles. The
    file's other groups are helper geometry (eyeballs, teeth, tongue, eyelashes, hair, tights
    and skirt proxies, joint cubes) that no scanner would see, and are left out."""
    vertices, quads, group = [], [], None
    with open(MAKEHUMAN) as obj:
        for line in obj:
            if line.startswith("v "):
                vertices.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("g "):
                group = line.split()[1]
            elif line.startswith("f ") and group == "body":
                quads.append([int(corner.split("/")[0]) - 1 for corner in line.split()[1:]])
    positions, quads = np.array(vertices), np.array(quads)
    quads = quads[(positions[quads, 1] < MAKEHUMAN_NECK_CUT).all(axis=1)]
    triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    used, compact = np.unique(triangles, return_inverse=True)
    return positions[used], compact.reshape(-1, 3)


KINDS = {
    "standard": standard,
    "whole_head": whole_head,
    "face_crop": face_crop,
    "frontal": frontal,
    "low_res": low_res,
    "high_res": high_res,
    "expressions": expressions,
    "hair": hair,
    "upper_body": upper_body,
    "full_body": full_body,
    "james": james_kind,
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
