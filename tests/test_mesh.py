"""fidmark.Mesh: numpy arrays in, numpy arrays out, the same values either way."""

import numpy as np
import pytest

import fidmark
from helpers import grid

SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float32)


def test_triangles_in_any_integer_dtype_and_float_precision():
    positions, triangles = grid(5)
    reference = fidmark.Mesh(positions, triangles)
    for index_dtype in (np.int32, np.int64, np.uint32):
        for float_dtype in (np.float32, np.float64):
            mesh = fidmark.Mesh(positions.astype(float_dtype), triangles.astype(index_dtype))
            assert mesh == reference
    assert reference.vertex_count == 25
    assert reference.face_count == reference.triangle_count == 32


def test_arrays_come_back_with_blender_dtypes():
    positions, triangles = grid(4)
    mesh = fidmark.Mesh(positions, triangles)
    assert mesh.positions.dtype == np.float32 and mesh.positions.shape == (16, 3)
    np.testing.assert_array_equal(mesh.positions, positions)
    for name in ("triangles", "triangle_corners", "loop_start", "loop_total", "corner_vert"):
        assert getattr(mesh, name).dtype == np.int32, name
    np.testing.assert_array_equal(mesh.triangles, triangles)
    np.testing.assert_array_equal(mesh.triangle_polygon, np.arange(18))
    assert mesh.uvs is None


def test_quads_and_blender_style_polygons_agree():
    quad = fidmark.Mesh(SQUARE, [[0, 1, 2, 3]])
    blender = fidmark.Mesh(SQUARE, loop_start=[0], corner_vert=np.arange(4, dtype=np.int32))
    explicit = fidmark.Mesh(SQUARE, loop_start=[0], loop_total=[4], corner_vert=[0, 1, 2, 3])
    assert quad == blender == explicit
    assert quad.triangle_count == 2
    np.testing.assert_array_equal(quad.triangle_polygon, [0, 0])


def test_mixed_polygons_keep_their_corners_and_uvs():
    positions = np.vstack([SQUARE, [[2, 0, 0]]]).astype(np.float32)
    uvs = np.arange(14, dtype=np.float32).reshape(7, 2) / 10
    mesh = fidmark.Mesh(positions, loop_start=[0, 4], corner_vert=[0, 1, 2, 3, 1, 4, 2], uvs=uvs)
    np.testing.assert_array_equal(mesh.loop_total, [4, 3])
    np.testing.assert_array_equal(mesh.uvs, uvs)
    corners = mesh.triangle_corners
    np.testing.assert_array_equal(mesh.corner_vert[corners], mesh.triangles)
    assert mesh.info()["has_uvs"] is True


def test_info_reports_topology():
    positions, triangles = grid(10)
    info = fidmark.Mesh(positions, triangles).info()
    assert info["vertices"] == 100 and info["triangles"] == 162
    assert info["components"] == 1 and info["boundary_loops"] == 1
    assert info["non_manifold_edges"] == 0 and info["non_manifold_vertices"] == 0
    assert info["inconsistently_wound_edges"] == 0
    assert tuple(info["bbox_min"]) == (0, 0, 0) and tuple(info["bbox_max"]) == (9, 9, 0)


def test_info_counts_the_edges_between_triangles_wound_against_each_other():
    positions, triangles = grid(10)
    turned = triangles.copy()
    turned[0] = turned[0][::-1]  # a corner triangle: two of its edges are shared
    assert fidmark.Mesh(positions, turned).info()["inconsistently_wound_edges"] == 2


def test_gil_is_released_during_compute():
    """With a 10 s switch interval, another thread can only run while fidmark has let go
    of the GIL; so ticks recorded during the call prove it was released."""
    import sys
    import threading
    import time

    positions, triangles = grid(400)
    ticks: list[float] = []
    stop = threading.Event()

    def ticker() -> None:
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.0005)

    old = sys.getswitchinterval()
    sys.setswitchinterval(10.0)
    thread = threading.Thread(target=ticker)
    try:
        thread.start()
        time.sleep(0.01)
        start = time.perf_counter()
        fidmark.Mesh(positions, triangles).info()
        end = time.perf_counter()
    finally:
        stop.set()
        thread.join()
        sys.setswitchinterval(old)
    assert any(start < t < end for t in ticks), "no other thread ran while fidmark computed"
