"""Bad input, listed once for every layer of fidmark.

Each case is one way a scan, an array, a file or a template can be wrong, with the answer
fidmark must give: the exception (by its name in the ``fidmark`` module, since the command line
has no classes) and a regular expression its message must match. Every layer's tests take
their cases from here, so a case added here is a case every layer must handle:

    tests/test_bad_inputs.py
        fidmark.Mesh, fidmark.load, fidmark.estimate, fidmark.Template, and the ``fidmark``
        command (exit status 1, the message on stderr, nothing on stdout, no output file)
    blender_tests/test_addon_bad_inputs.py
        the Estimate markers operator (CANCELLED with an ERROR report; objects, meshes and
        their vertex positions, collections, vertex groups and undo history as they were)
        and the headless command (that scan fails with its message, the others are written,
        exit status 1)

What each layer is handed, and what fidmark says (x: refused with the message; ok: must work;
-: the layer cannot be handed it):

    scan                          arrays file CLI operator headless  fidmark says
    no vertices                   x      x    x   x        x         the mesh has no vertices
    vertices but no faces         x      x    x   x        x         the mesh has no faces
    NaN coordinate                x      x    x   x        x         vertex 2 has a non-finite..
    infinite coordinate           x      x    x   x        x         vertex 3 has a non-finite..
    index past the vertices       x      x    x   -        x         polygon 1 refers to vertex 7
    negative index                x      x    x   -        x         ... refers to vertex -1
    two-corner polygon            x      x    x   -        x         polygon 1 has 2 corners
    only degenerate polygons      x      x    x   x        x         every polygon ... repeats
      (every polygon repeats a vertex)
    only zero-area faces          x      x    x   x        x         nothing is left after ...
    a grid as a triangle soup     x      x    x   x        x         does not look like a face
      (welded first, then a grid)
    two faces only                x      x    x   x        x         alignment needs at least 16
    1,000,000 separate triangles  x      x    x   x        x         1000000 separate pieces
    not a face (a sphere)         x      x    x   x        x         does not look like a face
    moved 10^7 edges off origin   x      x    x   x        x         lies far from the origin
    faces joining far vertices    x      x    x   x        x         faces refer to the wrong..
      (a file with a lost vertex line: the faces shifted)
    a face 1000x too big          ok     ok   ok  ok       ok        (same markers, 1000x)
    a third of its faces wound    ok     ok   ok  ok       ok        (same markers)
      the other way
    NaN on vertices no face uses  ok     ok   ok  ok       ok        (same markers; dropped as
                                                                   unreferenced vertices)
    a face as a triangle soup     ok     ok   ok  ok       ok        (same markers)
      (STL-style: no two triangles share a vertex, as a split at UV seams is in places)
    polygons repeating a vertex   ok     ok   ok  ok       ok        (same markers; `a b b c`
      (a tenth of the triangles as `a b b c`, as many `a a b` added)  is the triangle a b c)
    a second face beside it       ok     ok   ok  ok       ok        (same markers on one face;
      (a whole copy kept, or a crown of 15% dropped: OTHER_PIECE)     a warning with the other
                                                                   piece's size)

    arrays (Python only)          wrong dtypes and shapes of every argument, one by one
                                  (ARRAY_CASES); odd but valid layouts give the same mesh
                                  (SAME_MESH_ARRAYS)
    odd but valid files           a byte-order mark (OBJ, PLY), Latin-1 comments and names, CR or
                                  CR LF line ends (SAME_MESH_FILES): the same mesh as plain text;
                                  a template with a byte-order mark: the same template
    files                         empty, not a number, binary junk, truncated PLY, a PLY header
                                  claiming 4e9 vertices, an index past 2^32, an index before
                                  the first vertex, .stl, missing (FILE_CASES): fidmark.load,
                                  CLI, headless
    memory                        a scan too large for the memory the process may have (an
                                  address-space limit): OutOfMemoryError with the need, before
                                  the work (fidmark.Mesh, fidmark.load, estimate, CLI); the
                                  interpreter goes on
    outputs                       over the scan, two at one path, a missing folder, a folder,
                                  device or pipe at the path, `-` twice: refused before the work
                                  (CLI, tests/test_bad_inputs.py); a symbolic link followed,
                                  a killed run's partial file removed (CLI, Mesh.save,
                                  Template.save, headless: blender_tests/test_addon_batch.py)
    templates                     junk, empty, {}, 100,000-deep nesting (arrays, objects),
                                  version 99, huge counts, a face past the mesh, wrong units,
                                  1 GB, missing (TEMPLATE_CASES): fidmark.Template, CLI
                                  (template show, estimate, align), operator, headless (refused
                                  before any scan, exit status 2)
    marker set                    one the template does not have: operator, headless (exit
                                  status 2), in the add-on's own tests

The operator cannot be handed an index past the vertices, a negative one or a two-corner
polygon: a Blender mesh holding one is corrupt (Blender may crash on it), and neither
Blender's importers nor its editing tools make one. A scan 1000x too big is not bad input:
fidmark is unit-agnostic, and a face in 10 µm units is a face.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

# --- meshes as plain arrays -----------------------------------------------------------------


@dataclass(frozen=True)
class Arrays:
    """A scan as the arrays fidmark.Mesh takes, faces Blender-style (so any polygon sizes)."""

    positions: np.ndarray  # (N, 3) float
    loop_start: np.ndarray  # (P,) int
    loop_total: np.ndarray  # (P,) int
    corner_vert: np.ndarray  # (C,) int

    @classmethod
    def of(cls, positions, faces=()) -> Arrays:
        """From positions and one vertex list per face."""
        totals = np.array([len(f) for f in faces], dtype=np.int64)
        return cls(
            positions=np.asarray(positions, dtype=np.float32).reshape(-1, 3),
            loop_start=np.cumsum(totals) - totals,
            loop_total=totals,
            corner_vert=np.array([v for f in faces for v in f], dtype=np.int64),
        )

    @classmethod
    def of_triangles(cls, positions, triangles: np.ndarray) -> Arrays:
        """From positions and a (T, 3) triangle array, without a Python loop (large cases)."""
        count = len(triangles)
        return cls(
            positions=np.asarray(positions, dtype=np.float32),
            loop_start=np.arange(count, dtype=np.int64) * 3,
            loop_total=np.full(count, 3, dtype=np.int64),
            corner_vert=np.asarray(triangles, dtype=np.int64).ravel(),
        )

    @classmethod
    def of_mesh(cls, mesh) -> Arrays:
        """A fidmark.Mesh's own arrays."""
        return cls(mesh.positions, mesh.loop_start, mesh.loop_total, mesh.corner_vert)

    def kwargs(self) -> dict:
        """Keyword arguments of fidmark.Mesh."""
        return {"positions": self.positions, "loop_start": self.loop_start,
                "loop_total": self.loop_total, "corner_vert": self.corner_vert}

    def faces(self) -> list[np.ndarray]:
        return [self.corner_vert[s:s + t] for s, t in zip(self.loop_start, self.loop_total)]

    def obj(self) -> bytes:
        """As a Wavefront OBJ file (1-based indices; NaN and infinities spelled nan, inf)."""
        lines = ["# a bad-input case of fidmark's tests"]
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in self.positions.tolist()]
        lines += ["f " + " ".join(str(v + 1) for v in face) for face in self.faces()]
        return ("\n".join(lines) + "\n").encode()

    def ply(self, binary: bool = True) -> bytes:
        """As a PLY file. Binary for large cases: one numpy buffer, no per-face Python work
        when every face has the same size."""
        header = (
            f"ply\nformat {'binary_little_endian' if binary else 'ascii'} 1.0\n"
            f"element vertex {len(self.positions)}\n"
            "property float x\nproperty float y\nproperty float z\n"
            f"element face {len(self.loop_start)}\n"
            "property list uchar int vertex_indices\nend_header\n"
        ).encode()
        if not binary:
            rows = [" ".join(repr(float(c)) for c in p) for p in self.positions]
            rows += [" ".join(map(str, [len(f), *f])) for f in self.faces()]
            return header + ("\n".join(rows) + "\n").encode()
        vertices = self.positions.astype("<f4").tobytes()
        sizes = np.unique(self.loop_total)
        if len(sizes) == 1:
            k = int(sizes[0])
            rows = np.empty(len(self.loop_start), dtype=[("n", "u1"), ("v", "<i4", (k,))])
            rows["n"], rows["v"] = k, self.corner_vert.reshape(-1, k)
            faces = rows.tobytes()
        else:
            faces = b"".join(np.array([len(f)], "u1").tobytes() + f.astype("<i4").tobytes()
                             for f in self.faces())
        return header + vertices + faces


SQUARE = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]


def square_with(point: int, axis: int, value: float) -> Arrays:
    positions = np.array(SQUARE, dtype=np.float32)
    positions[point, axis] = value
    return Arrays.of(positions, [[0, 1, 2], [0, 2, 3]])


def collinear_strip(n: int = 300) -> Arrays:
    """Triangles along a line: every face has zero area."""
    return Arrays.of([[i, 0, 0] for i in range(n)], [[i, i + 1, i + 2] for i in range(n - 2)])


def bumpy_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid with a bump in it, two triangles per cell: a surface with some shape."""
    ys, xs = np.mgrid[0:n, 0:n] / (n - 1)
    zs = 0.3 * np.exp(-((xs - 0.5) ** 2 + (ys - 0.5) ** 2) / 0.05)
    positions = np.stack([xs.ravel(), ys.ravel(), zs.ravel()], axis=1)
    v = (np.mgrid[0:n - 1, 0:n - 1] * np.array([n, 1])[:, None, None]).sum(0).ravel()
    triangles = np.concatenate([np.stack([v, v + 1, v + n + 1], 1),
                                np.stack([v, v + n + 1, v + n], 1)])
    return positions, triangles


def triangle_soup(n: int = 30) -> Arrays:
    """The bumpy grid with every triangle on its own three vertices, as an unwelded export
    (STL-style) writes a surface: the same shape, but no two triangles share a vertex. The
    cleanup welds it back into the grid, which is not a face."""
    positions, triangles = bumpy_grid(n)
    return as_triangle_soup(positions, triangles)


def as_triangle_soup(positions, triangles) -> Arrays:
    """The triangles each on their own three vertices (copies at the same positions)."""
    triangles = np.asarray(triangles)
    return Arrays.of_triangles(np.asarray(positions)[triangles.ravel()],
                               np.arange(triangles.size).reshape(-1, 3))


MILLION = 1_000_000


def separate_triangles(count: int = MILLION) -> Arrays:
    """`count` small triangles scattered in a 100-unit box, none touching another."""
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float32)
    offsets = np.random.default_rng(1).random((count, 1, 3), dtype=np.float32) * 100
    return Arrays.of_triangles((offsets + corners).reshape(-1, 3),
                               np.arange(3 * count).reshape(-1, 3))


def uv_sphere(segments: int = 8) -> Arrays:
    """A closed sphere: a clean surface, but no face. Small, so the alignment that has to
    give up on it (it tries every start) gives up quickly."""
    rings = segments - 1
    theta = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    phi = np.linspace(0, np.pi, segments + 1)[1:-1]
    t, p = np.meshgrid(theta, phi)
    body = np.stack([np.sin(p) * np.cos(t), np.sin(p) * np.sin(t), np.cos(p)], -1)
    positions = np.vstack([body.reshape(-1, 3), [[0, 0, 1], [0, 0, -1]]])
    top, bottom = rings * segments, rings * segments + 1
    faces = []
    for r in range(rings - 1):
        for c in range(segments):
            a, b = r * segments + c, r * segments + (c + 1) % segments
            faces.append([a, b, b + segments, a + segments])
    last = (rings - 1) * segments
    faces += [[top, (c + 1) % segments, c] for c in range(segments)]
    faces += [[bottom, last + c, last + (c + 1) % segments] for c in range(segments)]
    return Arrays.of(positions, faces)


def scrambled() -> Arrays:
    """The bumpy grid with every twentieth vertex's position swapped with another's: faces
    that join vertices far apart, as a file whose faces refer to the wrong vertices has (an
    OBJ that lost its first vertex line to a byte-order mark gave james 11% of such edges)."""
    positions, triangles = bumpy_grid(30)
    positions = positions.copy()
    rng = np.random.default_rng(5)
    for a, b in rng.integers(0, len(positions), size=(len(positions) // 20, 2)):
        positions[[a, b]] = positions[[b, a]]
    return Arrays.of_triangles(positions, triangles)


def far_from_origin() -> Arrays:
    """The bumpy grid (edges about 0.034) moved 3 x 10^5 off, where 32-bit floats are 0.031
    apart: its shape is rounded away before fidmark sees it, as a georeferenced scan's is."""
    positions, triangles = bumpy_grid(30)
    return Arrays.of_triangles(positions + 3e5, triangles)


# --- scans ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Refusal:
    """What fidmark answers: an exception of the ``fidmark`` module and its message."""

    error: str  # "MeshError", "FileError", "EstimateError", "TemplateError"
    message: str  # a regular expression, searched in the message

    def matches(self, text: str) -> bool:
        return re.search(self.message, text) is not None


@dataclass(frozen=True)
class ScanCase:
    """A bad scan. `refusal` is what fidmark says of its arrays: fidmark.Mesh refuses it when
    `stage` is "mesh"; otherwise the mesh is fine and fidmark.estimate refuses it. Written
    as a `file_format` file, it is refused the same way (with the file's name in front),
    unless `file_refusal` says how that file format's reader puts it."""

    id: str
    make: Callable[[], Arrays] = field(repr=False)
    stage: str  # "mesh" or "estimate"
    refusal: Refusal
    file_format: str = "obj"
    file_refusal: Refusal | None = None
    in_blender: bool = True  # a valid Blender mesh can hold it
    large: bool = False  # costs a second or more per layer

    def file_bytes(self) -> bytes:
        return self.make().obj() if self.file_format == "obj" else self.make().ply()

    def write(self, folder: Path) -> Path:
        path = folder / f"{self.id}.{self.file_format}"
        path.write_bytes(self.file_bytes())
        return path

    @property
    def refusal_of_file(self) -> Refusal:
        return self.file_refusal or self.refusal


def _mesh(message: str) -> Refusal:
    return Refusal("MeshError", message)


def _estimate(message: str) -> Refusal:
    return Refusal("EstimateError", message)


SCAN_CASES = [
    ScanCase("no-vertices", lambda: Arrays.of(np.zeros((0, 3))), "mesh",
             _mesh(r"the mesh has no vertices")),
    ScanCase("no-faces", lambda: Arrays.of(SQUARE[:3]), "mesh",
             _mesh(r"the mesh has no faces")),
    ScanCase("nan", lambda: square_with(2, 1, np.nan), "mesh",
             _mesh(r"vertex 2 has a non-finite coordinate \(1, NaN, 0\)")),
    ScanCase("inf", lambda: square_with(3, 0, -np.inf), "mesh",
             _mesh(r"vertex 3 has a non-finite coordinate \(-inf, 1, 0\)")),
    ScanCase("index-out-of-range", lambda: Arrays.of(SQUARE, [[0, 1, 2], [0, 2, 7]]), "mesh",
             _mesh(r"polygon 1 refers to vertex 7 but the mesh has 4 vertices"),
             in_blender=False),
    # OBJ reads a negative index as counting back from the last vertex, so it goes as PLY.
    ScanCase("negative-index", lambda: Arrays.of(SQUARE, [[0, 1, 2], [0, -1, 2]]), "mesh",
             _mesh(r"polygon 1 refers to vertex -1 but the mesh has 4 vertices"),
             file_format="ply",
             file_refusal=Refusal("FileError", r"face 1 refers to vertex -1 but the file has 4 "
                                               r"vertices"),
             in_blender=False),
    ScanCase("two-corners", lambda: Arrays.of(SQUARE, [[0, 1, 2], [2, 3]]), "mesh",
             _mesh(r"polygon 1 has 2 corners; a face needs at least 3"),
             file_refusal=Refusal("FileError", r"line 7: a face needs at least 3 corners, this "
                                               r"one has 2"),
             in_blender=False),
    # A polygon repeating a vertex is degenerate, not wrong (see SAME_FACE); a scan of
    # nothing else has no surface.
    ScanCase("only-degenerate-polygons", lambda: Arrays.of(SQUARE, [[0, 1, 1], [2, 3, 3, 2]]),
             "mesh", _mesh(r"every polygon of the mesh \(2\) repeats a vertex, so it has no "
                           r"surface")),
    ScanCase("zero-area", collinear_strip, "estimate",
             _estimate(r"cleanup failed: nothing is left after duplicate and degenerate "
                       r"triangles")),
    ScanCase("triangle-soup", triangle_soup, "estimate",
             _estimate(r"this does not look like a face")),
    ScanCase("two-faces", lambda: Arrays.of(SQUARE, [[0, 1, 2], [0, 2, 3]]), "estimate",
             _estimate(r"alignment failed: the scan has 4 points; alignment needs at least 16")),
    ScanCase("million-triangles", separate_triangles, "estimate",
             _estimate(rf"the scan is {MILLION} separate pieces and cleanup keeps only the "
                       r"largest, which has 3 vertices"),
             file_format="ply", large=True),
    ScanCase("sphere", uv_sphere, "estimate", _estimate(r"this does not look like a face")),
    ScanCase("scrambled", scrambled, "estimate",
             _estimate(r"cleanup failed: [\d.]+% of the scan's edges are over 10 times its "
                       r"median edge length .*faces refer to the wrong vertices")),
    ScanCase("far-from-origin", far_from_origin, "estimate",
             _estimate(r"cleanup failed: the scan lies far from the origin: its coordinates "
                       r"reach 3.*e5, where 32-bit floats are .* apart")),
]

SCANS = {case.id: case for case in SCAN_CASES}

# A scan in other units is not bad input: fidmark is unit-agnostic. The face in units 1000x
# smaller than its own (centimetres -> 10 µm) must give the same markers, 1000x further out.
TOO_BIG = 1000.0


def scaled(arrays: Arrays, factor: float) -> Arrays:
    return Arrays(arrays.positions * np.float32(factor), arrays.loop_start, arrays.loop_total,
                  arrays.corner_vert)


def wound_every_which_way(arrays: Arrays, share: float = 1 / 3, seed: int = 3) -> Arrays:
    """The scan with about `share` of its faces wound the other way round (their corners
    listed backwards from the first), as a scan merged from several views can come: the
    cleanup turns them to agree with the rest, and the markers are the same."""
    turned = np.random.default_rng(seed).random(len(arrays.loop_start)) < share
    # Corner k of a turned polygon of n corners takes corner (n - k) % n.
    polygon = np.repeat(np.arange(len(arrays.loop_start)), arrays.loop_total)
    start, total = arrays.loop_start[polygon], arrays.loop_total[polygon]
    k = np.arange(len(arrays.corner_vert)) - start
    source = np.where(turned[polygon], start + (total - k) % total, start + k)
    return Arrays(arrays.positions, arrays.loop_start, arrays.loop_total,
                  arrays.corner_vert[source])


def face_as_triangle_soup(arrays: Arrays) -> Arrays:
    """The scan's triangulation (fidmark's own) as a triangle soup (see
    :func:`as_triangle_soup`)."""
    import fidmark

    mesh = fidmark.Mesh(**arrays.kwargs())
    return as_triangle_soup(mesh.positions, mesh.triangles)


def with_repeated_vertices(arrays: Arrays, share: float = 0.1, seed: int = 4) -> Arrays:
    """The scan with about `share` of its triangles written as quads that repeat a corner
    (`a b b c`, as some exporters write them) and as many zero-area triangles (`a a b`)
    added: the same surface, and the same markers."""
    rng = np.random.default_rng(seed)
    polygons = [arrays.corner_vert[start:start + total]
                for start, total in zip(arrays.loop_start, arrays.loop_total)]
    doubled = rng.random(len(polygons)) < share
    polygons = [np.insert(p, 1, p[1]) if d and len(p) == 3 else p
                for p, d in zip(polygons, doubled)]
    polygons += [np.array([p[0], p[0], p[-1]]) for p, d in zip(polygons, doubled) if d]
    totals = np.array([len(p) for p in polygons])
    return Arrays(arrays.positions, np.concatenate([[0], np.cumsum(totals)[:-1]]), totals,
                  np.concatenate(polygons))


def beside_a_copy(arrays: Arrays, share: float = 1.0) -> tuple[Arrays, np.ndarray]:
    """The scan and, a width and a half apart from it, a separate copy of its top `share` of
    polygons (by their centres' height: a piece in one, the crown); and the copy's offset.
    A whole copy is kept by the cleanup (a second face), a crown of 15% dropped; either way
    the markers are on one face, and a warning names the other piece with its size."""
    positions = arrays.positions
    offset = np.array([2.5 * np.ptp(positions[:, 0]), 0, 0], dtype=np.float32)
    faces = arrays.faces()
    heights = np.array([positions[f, 1].mean() for f in faces])
    copied = [f for f, h in zip(faces, heights) if h >= np.quantile(heights, 1 - share)]
    faces = faces + [f + len(positions) for f in copied]
    totals = np.array([len(f) for f in faces])
    return (Arrays(np.concatenate([positions, positions + offset]),
                   np.concatenate([[0], np.cumsum(totals)[:-1]]), totals,
                   np.concatenate(faces)), offset)


# A scan holding another piece that may be a face: the markers on one face, a warning that
# names the other piece's size (kept: "another separate piece"; dropped: "dropped a
# separate piece").
OTHER_PIECE = {"a-second-face": (1.0, r"another separate piece of \d+ triangles "
                                      r"\((9\d|10\d)% of"),
               "a-crown-beside-it": (0.15, r"the cleanup dropped a separate piece of \d+ "
                                           r"triangles \(1\d% of")}


def with_nan_vertices_no_face_uses(arrays: Arrays, count: int = 3) -> Arrays:
    """The scan with `count` NaN vertices appended that no face uses (exporters leave such
    placeholders): dropped with the other unused vertices, and the same markers."""
    padding = np.full((count, 3), np.nan, dtype=arrays.positions.dtype)
    return Arrays(np.vstack([arrays.positions, padding]), arrays.loop_start, arrays.loop_total,
                  arrays.corner_vert)


# Scans that are not bad input though they look odd: the same face, and the same markers.
SAME_FACE = {"wound-every-which-way": wound_every_which_way,
             "triangle-soup": face_as_triangle_soup,
             "repeated-vertices": with_repeated_vertices,
             "nan-vertices-no-face-uses": with_nan_vertices_no_face_uses}


# "The same markers" allows for fidmark's own noise: scaling by 1000 rounds every coordinate
# anew (by 1024 it would not, and the markers come out identical), which turns the alignment
# by a few tenths of a degree; the markers follow by a fraction of a millimetre on the 17 cm
# ICT face. Offsets are fractions of the face's size.
SAME_MARKERS_MEDIAN = 0.001
SAME_MARKERS_MAX = 0.005


def assert_same_markers_scaled(small: np.ndarray, big: np.ndarray, factor: float) -> None:
    """Marker positions `big` are `small`, `factor` times further out, within that noise."""
    size = np.ptp(small, axis=0).max()
    offsets = np.linalg.norm(np.asarray(big) / factor - small, axis=1) / size
    assert np.median(offsets) < SAME_MARKERS_MEDIAN and offsets.max() < SAME_MARKERS_MAX, (
        f"markers moved by {np.median(offsets):.1e} (median) and up to {offsets.max():.1e} of "
        f"the face's size")


# --- numpy arrays of the wrong kind (the Python layer only) ---------------------------------

# fidmark.Mesh keyword arguments for a good two-triangle square, and one bad argument at a time.
GOOD = {"positions": np.array(SQUARE, dtype=np.float32),
        "faces": np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)}
BLENDER_STYLE = {"positions": GOOD["positions"], "loop_start": np.array([0, 3]),
                 "corner_vert": GOOD["faces"].ravel()}


@dataclass(frozen=True)
class ArrayCase:
    id: str
    kwargs: Callable[[], dict] = field(repr=False)
    message: str  # regular expression; the error is always fidmark.MeshError


def _with(base: dict = GOOD, **changes) -> Callable[[], dict]:
    return lambda: {**base, **changes}


def _masked_positions() -> np.ma.MaskedArray:
    return np.ma.masked_array(GOOD["positions"], mask=np.eye(4, 3, dtype=bool))


P, F = GOOD["positions"], GOOD["faces"]
_ARRAY_KINDS = r"must be an \(N, 3\) array of numbers"
_FACE_KINDS = r"faces must be an \(M, k\) array of integers"

ARRAY_CASES = [
    ArrayCase("positions-bool", _with(positions=P.astype(bool)), _ARRAY_KINDS + r".* kind 'b'"),
    ArrayCase("positions-complex", _with(positions=P.astype(complex)),
              _ARRAY_KINDS + r".* kind 'c'"),
    ArrayCase("positions-object", _with(positions=P.astype(object)),
              _ARRAY_KINDS + r".* kind 'O'"),
    ArrayCase("positions-str", _with(positions=P.astype(str)), _ARRAY_KINDS + r".* kind 'U'"),
    ArrayCase("positions-datetime", _with(positions=P.astype("datetime64[s]")),
              _ARRAY_KINDS + r".* kind 'M'"),
    ArrayCase("positions-structured",
              _with(positions=np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])),
              _ARRAY_KINDS + r", got shape \(4,\) of dtype kind 'V'"),
    ArrayCase("positions-none", _with(positions=None), _ARRAY_KINDS + r", got shape \(\)"),
    ArrayCase("positions-flat", _with(positions=P.ravel()),
              _ARRAY_KINDS + r", got shape \(12,\)"),
    ArrayCase("positions-3d", _with(positions=P[None]), _ARRAY_KINDS + r", got shape \(1, 4, 3\)"),
    ArrayCase("positions-n-by-4", _with(positions=np.hstack([P, P[:, :1]])),
              _ARRAY_KINDS + r", got shape \(4, 4\)"),
    ArrayCase("positions-n-by-2", _with(positions=P[:, :2]),
              _ARRAY_KINDS + r", got shape \(4, 2\)"),
    # float64 past float32's range becomes infinite on the way in, and is found as such.
    ArrayCase("positions-overflow",
              _with(positions=np.where(np.eye(4, 3) > 0, 1e39, P.astype(np.float64))),
              r"vertex 0 has a non-finite coordinate \(inf, 0, 0\); 3 vertices that faces use"),
    ArrayCase("positions-ragged", _with(positions=[[0, 0, 0], [1, 0], [1, 1, 0], [0, 1, 0]]),
              r"positions is not array-like: .*inhomogeneous"),
    ArrayCase("positions-masked", _with(positions=_masked_positions()),
              r"positions is a masked array with 3 masked entries"),
    ArrayCase("faces-float", _with(faces=F.astype(np.float32)),
              _FACE_KINDS + r", got shape \(2, 3\) of dtype kind 'f'"),
    ArrayCase("faces-bool", _with(faces=F.astype(bool)), _FACE_KINDS + r".* kind 'b'"),
    ArrayCase("faces-object", _with(faces=F.astype(object)), _FACE_KINDS + r".* kind 'O'"),
    ArrayCase("faces-str", _with(faces="0 1 2"), _FACE_KINDS + r", got shape \(\) of dtype kind 'U'"),
    ArrayCase("faces-flat", _with(faces=F.ravel()), _FACE_KINDS + r", got shape \(6,\)"),
    ArrayCase("faces-3d", _with(faces=F[None]), _FACE_KINDS + r", got shape \(1, 2, 3\)"),
    ArrayCase("faces-transposed", _with(faces=F.T), r"polygon 0 has 2 corners"),
    ArrayCase("faces-no-columns", _with(faces=np.zeros((2, 0), dtype=int)),
              r"polygon 0 has 0 corners"),
    ArrayCase("faces-ragged", _with(faces=[[0, 1, 2], [0, 2]]), r"faces is not array-like"),
    ArrayCase("faces-past-int32", _with(faces=np.array([[0, 1, 2**40]])),
              r"polygon 0 refers to vertex 1099511627776 but the mesh has 4 vertices"),
    # uint64 past int64 used to wrap around and be reported as vertex -1.
    ArrayCase("faces-uint64-max", _with(faces=np.array([[0, 1, 2], [0, 2, 2**64 - 1]], np.uint64)),
              r"faces\[1, 2\] is 18446744073709551615, more than fidmark's limit of 4294967295"),
    ArrayCase("faces-missing", lambda: {"positions": P}, r"no faces given"),
    ArrayCase("faces-twice", _with(BLENDER_STYLE, faces=F), r"not both"),
    ArrayCase("uvs-n-by-3", _with(uvs=np.zeros((6, 3))),
              r"uvs must be an \(N, 2\) array of numbers, got shape \(6, 3\)"),
    ArrayCase("uvs-str", _with(uvs=np.zeros((6, 2), dtype=str)), r"uvs must be .* kind 'U'"),
    ArrayCase("uvs-short", _with(uvs=np.zeros((5, 2))), r"UVs has 5 entries but 6 were expected"),
    ArrayCase("uvs-nan", _with(uvs=np.full((6, 2), np.nan)), r"UV of corner 0 is not finite"),
    ArrayCase("loop-start-float", _with(BLENDER_STYLE, loop_start=np.array([0.0, 3.0])),
              r"loop_start must be a 1-D array of integers, got shape \(2,\) of dtype kind 'f'"),
    ArrayCase("loop-start-2d", _with(BLENDER_STYLE, loop_start=np.array([[0, 3]])),
              r"loop_start must be a 1-D array of integers, got shape \(1, 2\)"),
    ArrayCase("corner-vert-2d", _with(BLENDER_STYLE, corner_vert=F),
              r"corner_vert must be a 1-D array of integers, got shape \(2, 3\)"),
    ArrayCase("loop-start-negative", _with(BLENDER_STYLE, loop_start=np.array([-1, 3])),
              r"loop_start must be non-negative, but entry 0 is -1"),
    # Without loop_total the sizes follow from the starts; those used to be reported as
    # "loop_total must be non-negative", an argument the caller never passed.
    ArrayCase("loop-start-decreasing", _with(BLENDER_STYLE, loop_start=np.array([3, 0])),
              r"loop_start must increase when loop_total is not given .* entry 1 is 0, below "
              r"entry 0 \(3\)"),
    ArrayCase("loop-start-past-corners", _with(BLENDER_STYLE, loop_start=np.array([0, 9])),
              r"loop_start entry 1 is 9, past the 6 corners of corner_vert"),
    ArrayCase("loop-total-negative",
              _with(BLENDER_STYLE, loop_total=np.array([3, -3])),
              r"loop_total must be non-negative, but entry 1 is -3"),
    # Used to read "the mesh has 1099511627776 loop_total".
    ArrayCase("loop-total-huge", _with(BLENDER_STYLE, loop_total=np.array([3, 2**40])),
              r"loop_total entry 1 is 1099511627776, more than fidmark's limit of 4294967295"),
    ArrayCase("corners-past-end",
              _with(BLENDER_STYLE, loop_total=np.array([3, 3]), corner_vert=np.arange(4)),
              r"polygon 1 uses corners 3\.\.6 but the mesh has only 4 corners"),
    ArrayCase("loop-total-short", _with(BLENDER_STYLE, loop_total=np.array([3])),
              r"loop_total has 1 entries but 2 were expected"),
    ArrayCase("loop-total-alone", lambda: {"positions": P, "loop_total": np.array([3, 3])},
              r"need both `loop_start` and `corner_vert`"),
]

# Layouts and dtypes numpy users hand over without thinking: each must give exactly the mesh
# of GOOD (float32 positions, int32 faces), not refuse it nor read its memory wrongly.
SAME_MESH_ARRAYS = {
    "positions-float16": _with(positions=P.astype(np.float16)),
    "positions-float64": _with(positions=P.astype(np.float64)),
    "positions-longdouble": _with(positions=P.astype(np.longdouble)),
    "positions-big-endian": _with(positions=P.astype(">f4")),
    "positions-fortran-order": _with(positions=np.asfortranarray(P)),
    "positions-every-other-row": _with(positions=np.repeat(P, 2, axis=0)[::2]),
    "positions-column-slice": _with(positions=np.hstack([P, np.full((4, 1), 9.0)])[:, :3]),
    "positions-int32": _with(positions=P.astype(np.int32)),
    "positions-uint8": _with(positions=P.astype(np.uint8)),
    "positions-list": _with(positions=P.tolist()),
    "positions-masked-nothing": _with(positions=np.ma.masked_array(P, mask=False)),
    "faces-uint8": _with(faces=F.astype(np.uint8)),
    "faces-int16": _with(faces=F.astype(np.int16)),
    "faces-uint64": _with(faces=F.astype(np.uint64)),
    "faces-big-endian": _with(faces=F.astype(">i4")),
    "faces-fortran-order": _with(faces=np.asfortranarray(F)),
    "faces-list": _with(faces=F.tolist()),
    "blender-style": _with(BLENDER_STYLE),
    "blender-style-uint64": _with(BLENDER_STYLE, loop_start=np.array([0, 3], np.uint64)),
}

# --- files (fidmark.load, the CLI, the headless command) ------------------------------------


@dataclass(frozen=True)
class FileCase:
    name: str  # the file name, whose extension picks the reader
    content: bytes | None  # None: the file does not exist
    refusal: Refusal
    sparse_size: int = 0  # when > 0, a sparse file of this size instead of `content`

    def write(self, folder: Path) -> Path:
        path = folder / self.name
        if self.sparse_size:
            with open(path, "wb") as out:
                out.truncate(self.sparse_size)
        elif self.content is not None:
            path.write_bytes(self.content)
        return path


_TRIANGLE = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"
_PLY_HEADER = (b"ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\n"
               b"property float y\nproperty float z\nelement face %d\n"
               b"property list uchar int vertex_indices\nend_header\n")

FILE_CASES = [
    FileCase("empty.obj", b"", Refusal("FileError", r"empty\.obj is empty")),
    FileCase("nothing.ply", b"", Refusal("FileError", r"nothing\.ply is empty")),
    FileCase("word.obj", _TRIANGLE.replace(b"v 0 1 0", b"v 0 1 zero") + b"f 1 2 3\n",
             Refusal("FileError", r"word\.obj, line 3: 'zero' is not a number")),
    FileCase("junk.obj", bytes(range(128, 256)) * 16,
             Refusal("FileError", r"junk\.obj, line 1: is not valid UTF-8 text")),
    FileCase("cut.ply", _PLY_HEADER % (3, 1) + b"\0" * 20,
             Refusal("FileError", r"cut\.ply: element 'vertex': the file ends early")),
    # A header may claim anything: 48 GB of vertices must not be allocated before reading.
    FileCase("claims.ply", _PLY_HEADER % (4_000_000_000, 4_000_000_000) + b"\0" * 64,
             Refusal("FileError", r"claims\.ply: element 'vertex': the file ends early")),
    # Used to say the index "points before the first vertex".
    FileCase("index.obj", _TRIANGLE + b"f 1 2 9999999999\n",
             Refusal("FileError", r"index\.obj, line 4: vertex index 9999999999 is more than "
                                  r"fidmark's limit of 4294967295")),
    FileCase("relative.obj", _TRIANGLE + b"f 1 2 -4\n",
             Refusal("FileError", r"relative\.obj, line 4: vertex index -4 points before the "
                                  r"first vertex")),
    FileCase("mesh.stl", b"solid x\nendsolid x\n",
             Refusal("FileError", r"mesh\.stl: unsupported file type")),
    FileCase("absent.obj", None, Refusal("FileError", r"cannot read .*absent\.obj")),
]

# Files that are not bad input though tools write them oddly: each must read as exactly the
# mesh of its plain spelling (fidmark.load, the CLI, the headless command).
_QUAD = _TRIANGLE + b"v 1 1 0\nf 1 2 3\nf 2 4 3\n"
_ASCII_PLY = (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
              b"property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
              b"end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
BOM = b"\xef\xbb\xbf"

SAME_MESH_FILES = {
    # Windows tools write a UTF-8 byte-order mark; it once cost the first vertex.
    "bom.obj": (BOM + _QUAD, _QUAD),
    "bom.ply": (BOM + _ASCII_PLY, _ASCII_PLY),
    # Comments and names need not be UTF-8: Latin-1 "é" in each.
    "latin1.obj": (b"# scann\xe9 lundi\no t\xeate\nusemtl peau_\xe9\n" + _QUAD, _QUAD),
    # Classic Mac OS line endings, and Windows ones.
    "cr.obj": (_QUAD.replace(b"\n", b"\r"), _QUAD),
    "crlf.obj": (_QUAD.replace(b"\n", b"\r\n"), _QUAD),
}

# --- templates (fidmark.Template, the CLI, the operator, the headless command) --------------


@dataclass(frozen=True)
class TemplateCase:
    id: str
    text: Callable[[str], str | None] = field(repr=False)  # from the built-in template's JSON
    refusal: Refusal
    sparse_size: int = 0

    def write(self, folder: Path, builtin_json: str) -> Path:
        path = folder / f"{self.id}.json"
        if self.sparse_size:
            with open(path, "wb") as out:
                out.truncate(self.sparse_size)
        else:
            text = self.text(builtin_json)
            if text is not None:
                path.write_text(text)
        return path


def _edited(edit: Callable[[dict], None]) -> Callable[[str], str]:
    def text(builtin_json: str) -> str:
        import json

        document = json.loads(builtin_json)
        edit(document)
        return json.dumps(document)

    return text


def _template(message: str) -> Refusal:
    return Refusal("TemplateError", message)


TEMPLATE_CASES = [
    TemplateCase("junk", lambda _: "not json at all", _template(r"not valid template JSON")),
    TemplateCase("empty", lambda _: "", _template(r"not valid template JSON")),
    TemplateCase("object", lambda _: "{}", _template(r"this is not a fidmark template")),
    TemplateCase("deep", lambda _: "[" * 100_000 + "]" * 100_000,
                 _template(r"not valid template JSON")),
    TemplateCase("deep-object", lambda _: '{"x":' * 100_000 + "1" + "}" * 100_000,
                 _template(r"this is not a fidmark template")),
    TemplateCase("version", _edited(lambda d: d.update(version=99)),
                 _template(r"template version 99 is not known to this fidmark")),
    TemplateCase("huge-counts", _edited(lambda d: d["mesh"].update(vertex_count=2**40)),
                 _template(r"template mesh positions: its count does not match the data")),
    TemplateCase("huge-face", _edited(lambda d: d["fiducials"][0].update(face=2**31)),
                 _template(r"fiducial \"\w+\": face 2147483648 does not exist")),
    TemplateCase("units", _edited(lambda d: d.update(units="cm")),
                 _template(r"template units must be \"m\", found \"cm\"")),
    TemplateCase("gigabyte", lambda _: None,
                 _template(r"more than the 67108864 bytes a template can be"),
                 sparse_size=1 << 30),
    TemplateCase("absent", lambda _: None, _template(r"cannot read template")),
]
