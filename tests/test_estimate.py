"""fidmark.estimate: the whole pipeline through the Python API, on the real james scan and
the ICT head; results in the input's own coordinates and numbering; errors as exceptions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import fidmark

REPO = Path(__file__).resolve().parents[1]
JAMES = REPO / ".cache" / "data" / "menpo3d" / "james.obj"


@pytest.fixture(scope="module")
def james() -> fidmark.Mesh:
    if not JAMES.exists():
        pytest.skip(f"{JAMES} is missing (run scripts/setup.sh)")
    return fidmark.load(JAMES)


@pytest.fixture(scope="module")
def james_estimate(james: fidmark.Mesh) -> fidmark.Estimate:
    return fidmark.estimate(james, markers="ibug68")


def test_every_marker_of_the_set_is_placed(james_estimate: fidmark.Estimate) -> None:
    markers = james_estimate.markers
    assert james_estimate.marker_set == "ibug68"
    assert markers.names == [f"ibug_{i:02d}" for i in range(68)]
    assert len(markers) == 68
    assert markers.positions.shape == (68, 3) and markers.positions.dtype == np.float32
    assert markers.face_vertices.shape == (68, 3) and markers.faces.dtype == np.int32
    assert ((markers.confidence >= 0) & (markers.confidence <= 1)).all()
    assert james_estimate.transform["success"]
    assert set(james_estimate.timings_ms) >= {"cleanup", "align", "fiducials", "markers", "total"}


def test_points_lie_on_the_input_mesh_in_its_numbering(james: fidmark.Mesh, james_estimate: fidmark.Estimate) -> None:
    markers = james_estimate.markers
    on_input = markers.faces >= 0
    assert on_input.mean() > 0.9
    corners = james.positions[markers.face_vertices[on_input]]
    rebuilt = np.einsum("nk,nkd->nd", markers.barycentric[on_input], corners)
    assert np.abs(rebuilt - markers.positions[on_input]).max() < 1e-3
    # face_vertices are the corners of the named input polygon.
    for face, corners in zip(markers.faces[on_input], markers.face_vertices[on_input]):
        start, total = james.loop_start[face], james.loop_total[face]
        assert set(corners) <= set(james.corner_vert[start : start + total])
    assert (markers.vertices >= 0).all() and (markers.vertices < james.vertex_count).all()


def test_the_markers_sit_on_the_face_where_the_landmarks_say(james_estimate: fidmark.Estimate) -> None:
    p = dict(zip(james_estimate.markers.names, james_estimate.markers.positions))
    # Outer eye corners on opposite sides of the nose tip, mouth corners below the eyes.
    eyes = p["ibug_45"] - p["ibug_36"]
    assert 70 < np.linalg.norm(eyes) < 115  # james is in mm
    assert np.linalg.norm(p["ibug_48"] - p["ibug_54"]) > 30
    assert np.dot(p["ibug_30"] - p["ibug_36"], eyes) > 0 and np.dot(p["ibug_30"] - p["ibug_45"], eyes) < 0


def test_json_has_the_documented_shape(james_estimate: fidmark.Estimate) -> None:
    report = json.loads(james_estimate.to_json())
    assert set(report) == {
        "confidence", "markers", "off_scan", "fiducials", "transform", "checks", "cleanup",
        "warnings", "timings_ms",
    }
    assert report["warnings"] == [] == james_estimate.warnings
    first = report["markers"][0]
    assert set(first) >= {"name", "position", "face", "barycentric", "vertex", "confidence"}
    listed = james_estimate.markers.to_list()
    assert [m["name"] for m in report["markers"]] == [m["name"] for m in listed]
    assert np.allclose([m["position"] for m in report["markers"]], [m["position"] for m in listed], atol=1e-4)


def test_progress_hears_every_stage_and_arrays_work_as_input(james: fidmark.Mesh) -> None:
    stages: list[tuple[str, float]] = []
    triangles = james.triangles
    found = fidmark.estimate(
        james.positions, triangles, markers="mocap", progress=lambda s, f: stages.append((s, f))
    )
    assert [s for s, _ in stages] == ["cleanup", "align", "curvature", "fiducials", "markers"]
    assert [f for _, f in stages] == sorted(f for _, f in stages)
    assert len(found.markers) == 58


def test_the_surface_fit_moves_markers_between_the_fiducials_only(
    james: fidmark.Mesh, james_estimate: fidmark.Estimate
) -> None:
    alone = fidmark.estimate(james, markers="ibug68", surface_fit=False)
    # The fiducials are found before the fit and do not depend on it.
    assert np.array_equal(alone.fiducials.positions, james_estimate.fiducials.positions)
    shift = np.linalg.norm(alone.markers.positions - james_estimate.markers.positions, axis=1)
    moved = dict(zip(alone.markers.names, shift))
    # The jaw line (0-16), far from every fiducial, follows the scan's surface: millimetres.
    assert np.median([moved[f"ibug_{i:02d}"] for i in range(17)]) > 1.0
    # The nose tip and the subnasale sit on their fiducials either way.
    assert moved["ibug_30"] < 0.5 and moved["ibug_33"] < 0.5


def test_a_scan_wound_the_other_way_gets_the_same_markers(
    james: fidmark.Mesh, james_estimate: fidmark.Estimate
) -> None:
    # The cleanup keeps the same triangles and fills the same holes (its border strips and
    # hole patches once depended on which way the border loops ran), so the alignment is the
    # same. The surface fit compares the scan's normals with the template's: they must point
    # out whichever way the triangles are wound (before they did not, and the fit left
    # james's jaw line 8.6 mm from where it puts it). What is left is rounding: curvature
    # and normals summed over corners in another order.
    triangles = james.triangles
    flipped = fidmark.estimate(james.positions, triangles[:, ::-1].copy(), markers="ibug68")
    assert flipped.transform["rotation"] == james_estimate.transform["rotation"]
    fiducials = np.linalg.norm(flipped.fiducials.positions - james_estimate.fiducials.positions, axis=1)
    assert fiducials.max() < 0.01  # mm
    moved = np.linalg.norm(flipped.markers.positions - james_estimate.markers.positions, axis=1)
    assert moved.max() < 0.1  # mm


def test_a_scan_with_triangles_wound_every_which_way_gets_the_same_markers(
    james: fidmark.Mesh, james_estimate: fidmark.Estimate
) -> None:
    # A third of james's triangles wound against their neighbours: the cleanup turns them to
    # agree with the rest, and cleans the mesh james is. Before, they broke its normals,
    # curvature and border walks, and markers moved by up to 16 mm. (Turned by swapping
    # their last two corners, they are turned back to james's own triangles to the corner;
    # wound the other way from another corner, the sums over corners would round otherwise.)
    triangles = james.triangles.copy()
    turned = np.random.default_rng(3).random(len(triangles)) < 0.3
    triangles[turned] = triangles[turned][:, [0, 2, 1]]
    mixed = fidmark.estimate(james.positions, triangles, markers="ibug68")
    wound = next(s for s in mixed.cleanup["steps"] if s["step"] == "triangles wound against their neighbours")
    # (A small island with most of its triangles turned keeps their winding instead.)
    assert 0.99 * turned.sum() <= wound["found"] <= turned.sum()
    assert mixed.transform["rotation"] == james_estimate.transform["rotation"]
    np.testing.assert_array_equal(mixed.markers.positions, james_estimate.markers.positions)
    np.testing.assert_array_equal(mixed.markers.faces, james_estimate.markers.faces)


def test_a_scan_split_at_its_uv_seams_gets_the_same_markers(
    james: fidmark.Mesh, james_estimate: fidmark.Estimate
) -> None:
    # As a format with one UV per vertex (PLY, glTF) stores james: a vertex for every UV it
    # has. Before the cleanup welded them, the seams cut james into 28 pieces, the largest
    # covering 18% of the face, and the estimate said "this does not look like a face".
    corners = np.concatenate([james.corner_vert[:, None], james.uvs], axis=1)
    split, corner_vert = np.unique(corners, axis=0, return_inverse=True)
    scan = fidmark.Mesh(james.positions[split[:, 0].astype(np.int64)],
                        loop_start=james.loop_start, loop_total=james.loop_total,
                        corner_vert=corner_vert.ravel())
    assert scan.info()["components"] > 20
    found = fidmark.estimate(scan, markers="ibug68")
    welded = next(s for s in found.cleanup["steps"] if s["step"] == "vertices at one position, welded")
    assert welded["found"] == scan.vertex_count - james.vertex_count
    # The copies are welded into the first of each vertex's, which keep james's own order.
    np.testing.assert_array_equal(found.markers.positions, james_estimate.markers.positions)


def test_an_edited_template_moves_the_estimate(james: fidmark.Mesh, tmp_path: Path) -> None:
    template = fidmark.Template.builtin()
    ibug = next(s for s in template.marker_sets if s["name"] == "ibug68")
    names = [m["name"] for m in ibug["markers"]]
    positions = np.array([m["position"] for m in ibug["markers"]])
    positions[57] += [0.0, 0.0, -0.006]  # lower lip marker 6 mm down
    edited = template.with_markers("ibug68", names, positions)
    path = tmp_path / "edited.json"
    edited.save(path)
    before = fidmark.estimate(james, markers="ibug68").markers.positions
    after = fidmark.estimate(james, template=str(path), markers="ibug68").markers.positions
    moved = np.linalg.norm(after - before, axis=1)
    assert moved[57] > 2.0  # mm, on james
    assert np.median(moved) < 0.5


def test_what_is_not_a_face_is_refused() -> None:
    u = np.linspace(0, 2 * np.pi, 40)
    v = np.linspace(0.1, np.pi - 0.1, 20)
    sphere = np.stack(np.meshgrid(u, v), -1).reshape(-1, 2)
    points = np.c_[np.cos(sphere[:, 0]) * np.sin(sphere[:, 1]), np.sin(sphere[:, 0]) * np.sin(sphere[:, 1]), np.cos(sphere[:, 1])]
    faces = [[j * 40 + i, j * 40 + (i + 1) % 40, (j + 1) * 40 + i] for j in range(19) for i in range(40)]
    with pytest.raises(fidmark.EstimateError):
        fidmark.estimate(points, np.array(faces))


def test_bad_arguments_are_refused(james: fidmark.Mesh, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no marker set 'nope'"):
        fidmark.estimate(james, markers="nope")
    with pytest.raises(TypeError):
        fidmark.estimate(james, np.zeros((1, 3), int))
    with pytest.raises(TypeError):
        fidmark.estimate(james.positions)
    with pytest.raises(fidmark.MeshError):
        fidmark.estimate(np.full((4, 3), np.nan), np.array([[0, 1, 2], [1, 2, 3]]))
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(fidmark.TemplateError):
        fidmark.estimate(james, template=bad)
    with pytest.raises(fidmark.TemplateError):
        fidmark.Template.builtin().with_markers("ibug68", ["a", "a"], np.zeros((2, 3)))


def test_a_failing_progress_callback_raises_its_own_error(james: fidmark.Mesh) -> None:
    def fail(stage: str, fraction: float) -> None:
        raise RuntimeError(f"stop at {stage}")

    with pytest.raises(RuntimeError, match="stop at cleanup"):
        fidmark.estimate(james, progress=fail)


def test_a_face_crop_is_a_face_and_names_the_markers_off_it(james: fidmark.Mesh) -> None:
    # james cut to a ball of 80 mm round the nose tip, as face datasets store scans: the eyes,
    # nose, mouth and chin are there, the upper forehead, the temples and the jaw line are not.
    full = fidmark.estimate(james)
    placed = dict(zip(full.markers.names, full.markers.positions))
    keep = (np.linalg.norm(james.positions[james.triangles] - placed["NOSE_TIP"], axis=2) < 80).all(axis=1)
    used, corners = np.unique(james.triangles[keep], return_inverse=True)
    crop = fidmark.estimate(james.positions[used], corners.reshape(-1, 3).astype(np.int32))

    assert full.off_scan == []
    assert {"FOREHEAD_UP_C", "TEMPLE_L", "TEMPLE_R", "JAW_L", "JAW_R"} <= set(crop.off_scan)
    assert not {"NOSE_TIP", "MOUTH_CORNER_L", "MOUTH_CORNER_R", "BROW_IN_L", "BROW_IN_R"} & set(crop.off_scan)
    report = json.loads(crop.to_json())
    assert report["off_scan"] == crop.off_scan
    flagged = [m["name"] for m in report["markers"] if m["off_scan"]]
    assert flagged == crop.off_scan
    off = np.isin(crop.markers.names, crop.off_scan)
    assert crop.markers.confidence[off].max() < crop.markers.confidence[~off].min() + 0.3
    for name in ("NOSE_TIP", "LIP_UP_C", "MOUTH_CORNER_L", "MOUTH_CORNER_R", "BROW_IN_L", "BROW_IN_R"):
        moved = np.linalg.norm(dict(zip(crop.markers.names, crop.markers.positions))[name] - placed[name])
        assert moved < 4.0, f"{name} moved {moved:.1f} mm from the whole scan's"


def test_the_checks_report_what_they_measured(james_estimate: fidmark.Estimate) -> None:
    checks = james_estimate.checks
    assert checks["fiducials_found"] == checks["fiducials"] == 18
    assert checks["fiducial_turn_degrees"] < 10 and abs(checks["fiducial_scale"] - 1) < 0.1
    assert checks["confidence"] > 0.5 and checks["problems"] == []
    assert james_estimate.confidence == min(checks["confidence"], james_estimate.transform["confidence"])


@pytest.mark.parametrize("factor", [2.0 ** -20, 2.0 ** 20, 2.0 ** 66])
def test_the_same_markers_at_every_scale(james: fidmark.Mesh, james_estimate: fidmark.Estimate,
                                         factor: float) -> None:
    """The estimate works on the scan scaled to a size of about one by a power of two, so a
    scan in any units gets the same markers relative to its size: exactly, for a scan scaled
    by a power of two (about 1e-6, 1e6 and 7e19 here), whose coordinates keep every digit.
    (Before, the spike step removed 499 triangles of james up to 1e8, 694 at 1e9 and none
    from 1e10, and at 1e20 squared lengths overflowed.)"""
    positions = (james.positions.astype(np.float64) * factor).astype(np.float32)
    scaled = fidmark.Mesh(positions=positions, loop_start=james.loop_start,
                          loop_total=james.loop_total, corner_vert=james.corner_vert)
    result = fidmark.estimate(scaled, markers="ibug68")
    np.testing.assert_array_equal(result.markers.positions / np.float32(factor),
                                  james_estimate.markers.positions)
    assert result.confidence == james_estimate.confidence
    assert result.transform["scale"] * factor == pytest.approx(
        james_estimate.transform["scale"], rel=1e-12)


@pytest.mark.parametrize("factor", [
    1e-6, 1e6,
    # Not yet: the outer right eye corner's 9 mm search sphere cuts its candidates in and out
    # with a pose a fraction of a degree off, and it jumps 13.6 units to the lid's crease (in
    # 5 of 8 roundings of james's coordinates at scale 1 too). Widening the sphere to 12 mm
    # holds it, but costs james 3.76 -> 4.86% (bench/README.md, the scan kinds' notes).
    pytest.param(1e20, marks=pytest.mark.xfail(reason="the outer eye corner is bistable")),
])
def test_the_same_markers_at_a_power_of_ten(james: fidmark.Mesh,
                                            james_estimate: fidmark.Estimate,
                                            factor: float) -> None:
    """A power of ten rounds every coordinate anew (by up to half a float's last digit), and
    the markers follow the surface, not those digits: within a thousandth of the face's size
    at the median and half a percent at most (james is 321 units across)."""
    positions = (james.positions.astype(np.float64) * factor).astype(np.float32)
    scaled = fidmark.Mesh(positions=positions, loop_start=james.loop_start,
                          loop_total=james.loop_total, corner_vert=james.corner_vert)
    result = fidmark.estimate(scaled, markers="ibug68")
    size = np.ptp(james.positions, axis=0).max()
    offsets = np.linalg.norm(result.markers.positions.astype(np.float64) / factor
                             - james_estimate.markers.positions, axis=1) / size
    assert np.median(offsets) < 1e-3 and offsets.max() < 5e-3, (
        f"markers moved by {np.median(offsets) * size:.2f} (median) and up to "
        f"{offsets.max() * size:.2f} of {size:.0f} units")


def test_a_byte_order_mark_costs_no_vertex(james: fidmark.Mesh,
                                           james_estimate: fidmark.Estimate,
                                           tmp_path: Path) -> None:
    """Windows tools write a UTF-8 byte-order mark; read as text it once dropped james's first
    vertex and shifted every face by one, and the shifted james got markers 9-22 mm off with
    confidence 1. Now the mark is read past; and a file whose faces are shifted anyway is
    refused for joining far-apart vertices."""
    path = tmp_path / "james.obj"
    path.write_bytes(b"\xef\xbb\xbf" + JAMES.read_bytes())
    assert fidmark.load(path) == james
    # The first vertex lost: every face refers to the vertex after the one it meant (faces on
    # the last vertex, which no longer exists, are left out).
    triangles = james.triangles
    kept = triangles[(triangles < len(james.positions) - 1).all(axis=1)]
    shifted = fidmark.Mesh(positions=james.positions[1:], faces=kept)
    with pytest.raises(fidmark.EstimateError, match="faces refer to the wrong vertices"):
        fidmark.estimate(shifted)


def test_nan_vertices_no_face_uses_cost_nothing(james: fidmark.Mesh,
                                               james_estimate: fidmark.Estimate,
                                               tmp_path: Path) -> None:
    """Exporters leave NaN in placeholder vertices no face uses: the scan is not refused for
    them, they are dropped with the other unreferenced vertices, and the markers are the
    same (appended after the scan's own vertices, so its numbering stays)."""
    positions = np.vstack([james.positions, np.full((3, 3), np.nan, np.float32)])
    padded = fidmark.Mesh(positions=positions, loop_start=james.loop_start,
                          loop_total=james.loop_total, corner_vert=james.corner_vert)
    result = fidmark.estimate(padded, markers="ibug68")
    np.testing.assert_array_equal(result.markers.positions, james_estimate.markers.positions)
    unreferenced = next(s for s in result.cleanup["steps"] if s["step"] == "unreferenced vertices")
    assert unreferenced["found"] == 3
    path = tmp_path / "padded.obj"
    path.write_bytes(JAMES.read_bytes() + b"v nan nan nan\n")
    assert fidmark.load(path).positions.shape[0] == james.positions.shape[0] + 1
