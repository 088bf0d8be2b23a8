"""fidmark.curvature: principal curvatures and directions of known shapes, its sign, units
and its errors."""

import numpy as np
import pytest

import fidmark
from helpers import grid


def icosphere(radius: float, subdivisions: int) -> fidmark.Mesh:
    """A subdivided icosahedron on a sphere, wound counter-clockwise seen from outside."""
    t = (1 + 5**0.5) / 2
    positions = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                 [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    triangles = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                 [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                 [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    positions = [np.array(p, dtype=np.float64) / np.linalg.norm(p) for p in positions]
    for _ in range(subdivisions):
        midpoints: dict[tuple[int, int], int] = {}

        def midpoint(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in midpoints:
                m = positions[a] + positions[b]
                positions.append(m / np.linalg.norm(m))
                midpoints[key] = len(positions) - 1
            return midpoints[key]

        finer = []
        for a, b, c in triangles:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            finer += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        triangles = finer
    return fidmark.Mesh(radius * np.array(positions), np.array(triangles))


def cylinder(radius: float, length: float, around: int, along: int):
    """An open cylinder about the z axis, wound outward; returns the mesh and which vertices
    are at least two rings away from its ends."""
    angles = np.linspace(0, 2 * np.pi, around, endpoint=False)
    heights = np.linspace(-length / 2, length / 2, along)
    a, z = np.meshgrid(angles, heights)
    positions = np.stack([radius * np.cos(a), radius * np.sin(a), z], axis=-1).reshape(-1, 3)
    row, col = np.mgrid[0 : along - 1, 0:around]
    v00 = row * around + col
    v01 = row * around + (col + 1) % around  # next around
    v10, v11 = v00 + around, v01 + around  # next along
    triangles = np.concatenate([np.stack([v00, v01, v11], -1).reshape(-1, 3),
                                np.stack([v00, v11, v10], -1).reshape(-1, 3)])
    rows = np.arange(along).repeat(around)
    interior = (rows >= 2) & (rows < along - 2)
    return fidmark.Mesh(positions, triangles), interior


def test_sphere_curvature_is_one_over_the_radius_and_positive_outward():
    for radius in (0.5, 2.0):
        k = fidmark.curvature(icosphere(radius, 4))
        assert k["fitted"].all()
        assert np.allclose(k["k1"], 1 / radius, rtol=0.02), (k["k1"].min(), k["k1"].max())
        assert np.allclose(k["k2"], 1 / radius, rtol=0.02), (k["k2"].min(), k["k2"].max())
        assert np.allclose(k["mean"], 1 / radius, rtol=0.02)
        assert np.allclose(k["gaussian"], 1 / radius**2, rtol=0.04)
        assert np.allclose(k["shape_index"], 1.0, atol=0.02)


def test_reversed_winding_turns_a_cap_into_a_cup():
    sphere = icosphere(2.0, 3)
    inward = fidmark.Mesh(sphere.positions, sphere.triangles[:, ::-1])
    outside, inside = fidmark.curvature(sphere), fidmark.curvature(inward)
    assert np.allclose(inside["k1"], -outside["k2"], atol=1e-5)
    assert np.allclose(inside["k2"], -outside["k1"], atol=1e-5)
    assert np.allclose(inside["shape_index"], -1.0, atol=0.02)


def test_cylinder_bends_across_the_axis_only():
    radius = 1.5
    mesh, interior = cylinder(radius, length=4.0, around=96, along=60)
    k = {name: values[interior] for name, values in fidmark.curvature(mesh).items()}
    assert np.allclose(k["k1"], 1 / radius, rtol=0.02), (k["k1"].min(), k["k1"].max())
    assert np.abs(k["k2"]).max() < 0.02 / radius
    assert np.abs(k["gaussian"]).max() < 0.02 / radius**2
    assert np.allclose(k["shape_index"], 0.5, atol=0.02)
    # The flat direction is the axis; the curved one goes around it.
    assert np.abs(k["d2"][:, 2]).min() > 0.99
    assert np.abs(k["d1"][:, 2]).max() < 0.1


def test_plane_has_no_curvature():
    positions, triangles = grid(12)
    k = fidmark.curvature(fidmark.Mesh(positions * 0.37, triangles))
    assert k["fitted"].all()
    for name in ("k1", "k2", "mean", "gaussian", "shape_index"):
        assert np.abs(k[name]).max() < 1e-5, name


def test_scaling_the_mesh_divides_curvature_by_the_scale():
    # A bumpy surface, so that every vertex has a different curvature.
    rng = np.random.default_rng(3)
    positions, triangles = grid(25)
    positions = positions.astype(np.float64)
    positions[:, 2] = 0.3 * np.sin(positions[:, 0] / 3) * np.cos(positions[:, 1] / 4)
    positions[:, 2] += rng.normal(scale=0.02, size=len(positions))
    original = fidmark.curvature(fidmark.Mesh(positions, triangles))
    for scale in (1e-3, 250.0):
        scaled = fidmark.curvature(fidmark.Mesh(positions * scale, triangles))
        for name in ("k1", "k2", "mean"):
            assert np.allclose(scaled[name] * scale, original[name], rtol=1e-3, atol=1e-5), name
        assert np.allclose(scaled["gaussian"] * scale**2, original["gaussian"], rtol=1e-3, atol=1e-5)
        assert np.allclose(scaled["shape_index"], original["shape_index"], atol=1e-3)
        # Directions do not depend on the units (up to sign).
        assert np.allclose(np.abs(np.sum(scaled["d1"] * original["d1"], axis=1)), 1.0, atol=1e-3)


def test_arrays_are_per_vertex_with_orthonormal_directions():
    mesh = icosphere(1.0, 2)
    k = fidmark.curvature(mesh)
    n = mesh.vertex_count
    assert set(k) == {"k1", "k2", "d1", "d2", "mean", "gaussian", "shape_index", "fitted"}
    for name in ("k1", "k2", "mean", "gaussian", "shape_index"):
        assert k[name].shape == (n,) and k[name].dtype == np.float32, name
    assert k["d1"].shape == (n, 3) and k["d2"].shape == (n, 3) and k["d1"].dtype == np.float32
    assert k["fitted"].dtype == np.bool_
    assert (k["k1"] >= k["k2"]).all()
    assert np.allclose(np.linalg.norm(k["d1"], axis=1), 1, atol=1e-5)
    assert np.abs(np.sum(k["d1"] * k["d2"], axis=1)).max() < 1e-4
    # Both directions lie in the sphere's tangent plane.
    normals = mesh.positions / np.linalg.norm(mesh.positions, axis=1, keepdims=True)
    assert np.abs(np.sum(k["d1"] * normals, axis=1)).max() < 0.02


def test_unreferenced_vertices_are_reported_unfitted():
    positions, triangles = grid(6)
    positions = np.concatenate([positions, [[50.0, 50.0, 50.0]]])
    k = fidmark.curvature(fidmark.Mesh(positions, triangles))
    assert not k["fitted"][-1] and k["fitted"][:-1].all()
    assert k["k1"][-1] == 0 and k["k2"][-1] == 0


def test_bad_meshes_raise_a_fidmark_error():
    with pytest.raises(fidmark.MeshError, match="curvature needs a fidmark.Mesh, got ndarray"):
        fidmark.curvature(np.zeros((3, 3)))
    one_triangle = fidmark.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(fidmark.MeshError, match="could not be fitted at any of the 3 vertices"):
        fidmark.curvature(one_triangle)
    # Collinear points: every triangle has zero area, so no vertex has a normal.
    line = fidmark.Mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], [[0, 1, 2], [1, 2, 3], [0, 2, 3]])
    with pytest.raises(fidmark.FidmarkError, match="could not be fitted"):
        fidmark.curvature(line)
