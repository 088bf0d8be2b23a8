"""fidmark.clean: the cleanup stage from Python."""

import sys
from pathlib import Path

import numpy as np
import pytest

import fidmark

from helpers import grid


def scan_with_island_and_spare_vertex():
    """A 20 x 20 grid, plus a floating triangle and one vertex nothing uses."""
    positions, triangles = grid(20)
    extra = np.array([[5, 5, 3], [6, 5, 3], [5, 6, 3], [0, 0, 9]], dtype=np.float32)
    n = len(positions)
    island = np.array([[n, n + 1, n + 2]], dtype=np.int32)
    return np.concatenate([positions, extra]), np.concatenate([triangles, island]), n


def test_clean_removes_the_island_and_maps_the_rest():
    positions, triangles, n = scan_with_island_and_spare_vertex()
    result = fidmark.clean(fidmark.Mesh(positions, triangles))
    mesh, report = result["mesh"], result["report"]
    assert mesh.vertex_count == n
    assert mesh.triangle_count == len(triangles) - 1
    assert report["output_components"] == 1
    assert report["output_boundary_loops"] == 1
    vertex_map = result["vertex_map"]
    assert vertex_map.dtype == np.int32 and vertex_map.shape == (n + 4,)
    assert (vertex_map[n:] == -1).all()
    np.testing.assert_array_equal(vertex_map[:n], np.arange(n))
    assert result["triangle_map"][-1] == -1
    np.testing.assert_array_equal(mesh.positions, positions[:n])
    normals = result["normals"]
    assert normals.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-5)


def test_holes_get_new_vertices_marked_minus_one():
    positions, triangles = grid(30)
    # Cut out the triangles around the centre vertex and its neighbours: one hole.
    centre = 15 * 30 + 15
    near = np.linalg.norm(positions - positions[centre], axis=1) < 2.5
    keep = ~near[triangles].any(axis=1)
    result = fidmark.clean(fidmark.Mesh(positions, triangles[keep]))
    report = result["report"]
    assert report["holes"]["filled"] == 1
    assert report["output_boundary_loops"] == 1
    origin = result["vertex_origin"]
    assert (origin == -1).sum() == report["holes"]["vertices_added"] > 0
    assert (result["triangle_origin"] == -1).sum() == report["holes"]["triangles_added"]


def test_options_are_keywords_and_checked():
    positions, triangles, _ = scan_with_island_and_spare_vertex()
    mesh = fidmark.Mesh(positions, triangles)
    kept = fidmark.clean(mesh, fill_holes=False, spike_max_angle_degrees=25.0)
    assert kept["report"]["holes"]["filled"] == 0
    with pytest.raises(ValueError, match="spike_max_angle_degrees"):
        fidmark.clean(mesh, spike_max_angle_degrees=400.0)
    with pytest.raises(ValueError, match="spike_min_height"):
        fidmark.clean(mesh, spike_min_height=-1.0)
    assert fidmark.clean(mesh, spike_min_height=0.0)["report"]["output_components"] == 1
    with pytest.raises(ValueError, match="no_such_option"):
        fidmark.clean(mesh, no_such_option=1)


def test_a_mesh_with_nothing_usable_raises_cleanup_error():
    mesh = fidmark.Mesh(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], dtype=np.float32), [[0, 1, 2]])
    with pytest.raises(fidmark.CleanupError, match="nothing is left"):
        fidmark.clean(mesh)
    assert issubclass(fidmark.CleanupError, fidmark.FidmarkError)


def test_ict_head_cleans_to_one_manifold_component(ict_neutral_path):
    result = fidmark.clean(fidmark.load(ict_neutral_path))
    report = result["report"]
    assert report["output_components"] == 1
    assert report["output_non_manifold_edges"] == 0
    assert report["output_non_manifold_vertices"] == 0
    # The eyeballs are separate components and go; UVs survive.
    assert result["mesh"].uvs is not None
    components = next(s for s in report["steps"] if s["step"] == "small components")
    assert components["found"] == 4
    # The ICT head is wound alike all over.
    wound = next(s for s in report["steps"] if s["step"] == "triangles wound against their neighbours")
    assert wound["found"] == 0


def test_hole_patches_on_synthetic_scans_are_smooth_inside_their_rims():
    """The accuracy benchmark's virtual scanner leaves a hundred-odd holes per scan (occlusion
    behind the nose, in the nostrils, at the eyes and ears, plus punched ones). Inside every
    patch's rim (triangles without a border vertex) neighbouring normals stay within
    max(30 degrees, the surrounding surface's own largest angle at the border); at the rim the
    border's own jaggedness can fold a few."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench" / "accuracy"))
    import synth

    if not (synth.ICT / "meta.json").exists():
        pytest.skip(f"ICT FaceKit data not found at {synth.ICT}")
    kit = synth.FaceKit.load()
    for actor, expression in [(0, "mild_smile"), (1, "jaw_open"), (2, "brow_raise")]:
        scan = synth.make_scan(kit, seed=0, actor=actor, expression=expression)
        holes = fidmark.clean(fidmark.Mesh(scan.positions, scan.triangles))["report"]["holes"]
        assert holes["filled"] > 100 and not holes["skipped"], (scan.name, holes)
        assert holes["folded_inside"] == 0, (scan.name, holes)
        assert holes["max_patch_inside_normal_angle_degrees"] > 10.0, (scan.name, holes)
        assert holes["folded"] < 0.1 * holes["filled"], (scan.name, holes)
